"""The reproduction page: every table Pan et al. (IEEE TCOM 2023) publish, regenerated from a result store beside
the published numbers (``experiments/published/*.csv``), with the ratio ours / published.

    python -m experiments.reproduction STORE [-o docs/reproduction.md] [--csv docs/reproduction.csv]
        [--experiment paper] [--normal-experiment paper-init-normal] [--normal-store STORE2]

STORE holds ``--experiment`` (experiments/paper.toml: route algorithms with their own initialisation, uniform
random for the textbook baselines) and, optionally, ``--normal-experiment`` (experiments/paper-init-normal.toml:
every route algorithm started as PSO-NGDP is, Eq. 17; ``--normal-store`` reads it from another store).  Hover
tables are given in both coverage modes: the experiment's own (its stored numbers) and the other one,
recomputed from the stored plans through the core evaluator.  Our statistics are those of
``wpcn_opt.experiments`` (``describe``: sample std); a published number that names no statistic (tables
'Select', 'PerformancePSONGDP' and the CPU times) is compared with our mean over the seeds.  The CSV holds every
compared number at full precision.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import sys
from dataclasses import dataclass
from pathlib import Path

from wpcn_opt.core._errors import ValidationError, format_value
from wpcn_opt.core._jsonio import write_text_atomic
from wpcn_opt.core._plan import Plan
from wpcn_opt.core._tour import order_tour, tour_length
from wpcn_opt.experiments import ResultStore
from wpcn_opt.experiments._stats import describe

__all__ = ["published", "collect", "compare", "render_markdown", "render_csv", "main", "GAP_FRACTION",
           "PUBLISHED_DIR", "HOVER_TABLES", "ROUTE_TABLES"]

PUBLISHED_DIR = Path(__file__).parent / "published"
#: a ratio further than this from 1 is flagged as a gap and needs a reason on the page (the brief of the
#: reproduction: "more than 10%")
GAP_FRACTION = 0.10
#: published table file -> (our quantity: decision strategy or "seconds", which statistic a "reported" number is)
HOVER_TABLES = {"hover_select": "cwms", "hover_cwms": "cwms", "hover_tems": "tems", "hover_seconds": "seconds"}
ROUTE_TABLES = ("route_f3", "route_stability", "route_seconds")
COVERAGE_MODES = ("paper", "distinct")
#: route variants: the experiment's own initialisation and the all-normal one
INITS = ("own", "normal")
#: wall-time limit of each shortest-tour solve of the tour evidence (20 points solve in well under a second)
TOUR_TIME_LIMIT_S = 10.0
#: the proposed algorithm of each stage, the denominator of the relative numbers
PROPOSED = {"hover": "nsga2-kv", "route": "pso-ngdp"}
_STATS = ("mean", "std", "max", "min")


def _read_commented_csv(path: Path) -> tuple[list[str], list[dict]]:
    lines = path.read_text(encoding="utf-8").splitlines()
    header = [ln[1:].strip() for ln in lines if ln.startswith("#")]
    rows = list(csv.DictReader(ln for ln in lines if not ln.startswith("#")))
    return header, rows


def published(name: str) -> tuple[str, list[dict]]:
    """The caption (our words) and rows (``metric``, ``statistic``, ``algorithm``, ``scenario``, ``value`` as a
    float) of one published table ``experiments/published/<name>.csv``."""
    header, rows = _read_commented_csv(PUBLISHED_DIR / f"{name}.csv")
    for r in rows:
        r["value"] = float(r["value"])
    return header[-1], rows


# ---------------------------------------------------------------------------------------------- our samples
@dataclass
class Samples:
    """Per-seed values from the store: (quantity, scenario, algorithm, variant) -> [values, seed order]."""
    values: dict
    experiments: dict     #: role ("hover", "own", "normal") -> experiment name, or None where absent
    counts: dict          #: experiment name -> kind -> {"total", "ok", "failed", "pending"}
    trials: dict          #: experiment name -> planned trials per cell (the seeds)
    coverage_mode: str    #: the mode the hover trials optimised and stored
    stores: dict          #: experiment name -> file name of the store it was read from
    scope: dict           #: experiment name -> (scenario variants, seeds) of its definition

    def get(self, quantity, scenario, algorithm, variant="") -> list:
        return self.values.get((quantity, scenario, algorithm, variant), [])


def _definition(store: ResultStore, name: str) -> dict | None:
    return next((e["definition"] for e in store.experiments() if e["name"] == name), None)


def collect(store_path, experiment: str = "paper", normal_experiment: str | None = "paper-init-normal", *,
            normal_store_path=None) -> Samples:
    """Read the finished trials of ``experiment`` (hover, and route with the algorithms' own initialisation) and
    of ``normal_experiment`` (route with init = normal; skipped when its store lacks it) from ``store_path``, or
    the latter from ``normal_store_path`` where given."""
    values: dict = {}
    with ResultStore(store_path, readonly=True) as store, \
            ResultStore(normal_store_path or store_path, readonly=True) as nstore:
        d = _definition(store, experiment)
        if d is None:
            raise ValidationError(f"No experiment {format_value(experiment)} in '{store.path}'; stored: "
                                  f"{', '.join(e['name'] for e in store.experiments()) or 'none'}.")
        nd = _definition(nstore, normal_experiment) if normal_experiment else None
        if nd is not None and nd.get("route", {}).get("init") != "normal":
            raise ValidationError(f"Experiment {format_value(normal_experiment)} does not start its route "
                                  "algorithms with init = 'normal'.")
        if d.get("route", {}).get("init") is not None:
            raise ValidationError(f"Experiment {format_value(experiment)} sets [route] init; the reference run "
                                  "keeps each algorithm's own initialisation.")
        mode = d["coverage_mode"]
        other = next(m for m in COVERAGE_MODES if m != mode)
        for r in sorted(store.rows(experiment, kind="hover", status="ok"), key=lambda r: r["seed"]):
            sc, alg = r["scenario"], r["algorithm"]
            values.setdefault(("seconds", sc, alg, ""), []).append(r["seconds"])
            for strategy in ("cwms", "tems"):
                stored = r["metrics"][strategy]
                plan = Plan.from_dict(store.plan_dict(r["key"], strategy)).replace(coverage_mode=other)
                o = plan.objectives
                for m, v in ((mode, stored), (other, {"f1": o.f1, "f2": o.f2})):
                    values.setdefault((f"{strategy} f1", sc, alg, m), []).append(float(v["f1"]))
                    values.setdefault((f"{strategy} f2", sc, alg, m), []).append(float(v["f2"]))
        if "route" in d:  # the straight closed tour through the route stage's input, as-is and shortest
            rin, strategy = d["route"]["input"], d["route"]["selection"]
            for r in sorted(store.rows(experiment, kind="hover", status="ok"), key=lambda r: r["seed"]):
                if r["algorithm"] != rin:
                    continue
                q = Plan.from_dict(store.plan_dict(r["key"], strategy)).hover_points
                values.setdefault(("tour as-is", r["scenario"], rin, ""), []).append(tour_length(q))
                values.setdefault(("tour shortest", r["scenario"], rin, ""), []).append(
                    tour_length(q, order_tour(q, "tsp", time_limit_s=TOUR_TIME_LIMIT_S)))
        names = {"hover": experiment, "own": experiment if "route" in d else None,
                 "normal": normal_experiment if nd is not None and "route" in nd else None}
        source = {"own": store, "normal": nstore}
        for variant in INITS:
            if names[variant] is None:
                continue
            for r in sorted(source[variant].rows(names[variant], kind="route", status="ok"),
                            key=lambda r: r["seed"]):
                values.setdefault(("f3", r["scenario"], r["algorithm"], variant), []).append(float(r["f3"]))
                values.setdefault(("route seconds", r["scenario"], r["algorithm"], variant), []).append(
                    float(r["seconds"]))
        where = {experiment: store}
        if names["normal"]:
            where[names["normal"]] = nstore
        counts = {n: st.counts(n) for n, st in where.items()}
        trials = {n: len(_definition(st, n).get("seeds", [])) for n, st in where.items()}
        scope = {n: ([v["name"] for v in _definition(st, n)["scenarios"]["names"]], _definition(st, n)["seeds"])
                 for n, st in where.items()}
        stores = {n: Path(st.path).name for n, st in where.items()}
    return Samples(values=values, experiments=names, counts=counts, trials=trials, coverage_mode=mode,
                   stores=stores, scope=scope)


# ---------------------------------------------------------------------------------------------- comparison
@dataclass
class Row:
    table: str
    scenario: str
    algorithm: str
    metric: str
    statistic: str
    variant: str          #: coverage mode (hover f1, f2), init (route) or "" (hover seconds)
    n: int
    ours: float
    published: float

    @property
    def ratio(self) -> float:
        return self.ours / self.published if self.published and not math.isnan(self.ours) else math.nan


def _stat(values, statistic: str) -> float:
    return describe(values)["mean" if statistic == "reported" else statistic]


def compare(s: Samples) -> dict:
    """table name -> [Row]: one row per published number and variant of ours."""
    out: dict = {}
    for name, strategy in HOVER_TABLES.items():
        _, pub = published(name)
        rows = out.setdefault(name, [])
        for p in pub:
            sc, alg, st = p["scenario"], p["algorithm"], p["statistic"]
            if strategy == "seconds":
                v = s.get("seconds", sc, alg)
                rows.append(Row(name, sc, alg, "seconds", st, "", len(v), _stat(v, st), p["value"]))
                continue
            for mode in COVERAGE_MODES:
                v = s.get(f"{strategy} {p['metric']}", sc, alg, mode)
                rows.append(Row(name, sc, alg, p["metric"], st, mode, len(v), _stat(v, st), p["value"]))
    for name in ROUTE_TABLES:
        _, pub = published(name)
        rows = out.setdefault(name, [])
        quantity = "route seconds" if name == "route_seconds" else "f3"
        for p in pub:
            for init in INITS:
                v = s.get(quantity, p["scenario"], p["algorithm"], init)
                rows.append(Row(name, p["scenario"], p["algorithm"], p["metric"], p["statistic"], init, len(v),
                                _stat(v, p["statistic"]), p["value"]))
    return out


def _relative(rows: list[Row], stage: str) -> dict:
    """(scenario, algorithm, variant) -> (published, ours) each divided by the proposed algorithm's."""
    ref = {(r.scenario, r.variant): r for r in rows if r.algorithm == PROPOSED[stage]}
    out = {}
    for r in rows:
        b = ref.get((r.scenario, r.variant))
        if b is not None and b.published and b.ours and not math.isnan(b.ours):
            out[(r.scenario, r.algorithm, r.variant)] = (r.published / b.published, r.ours / b.ours)
    return out


def _closer(ratios: dict) -> str:
    """The variant whose ratio is nearest 1 on a log scale ("-" when a ratio is missing or not positive, "same"
    when the variants agree)."""
    if any(math.isnan(x) or x <= 0 for x in ratios.values()):
        return "-"
    if len(set(ratios.values())) == 1:
        return "same"
    return min(ratios, key=lambda m: abs(math.log(ratios[m])))


def _gap(row: Row) -> bool:
    """More than ``GAP_FRACTION`` from the published number (equal zeros are no gap; missing values are)."""
    if row.n and row.ours == row.published:
        return False
    return math.isnan(row.ratio) or abs(row.ratio - 1.0) > GAP_FRACTION


# ---------------------------------------------------------------------------------------------- rendering
def _num(v: float) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    a = abs(v)
    return f"{v:.0f}" if a >= 1000 else f"{v:.1f}" if a >= 10 else f"{v:.2f}" if a >= 0.1 else f"{v:.3f}"


def _ratio(v: float) -> str:
    return "-" if math.isnan(v) else f"{v:.2f}"


def _n(n: int, full: int) -> str:
    return f"{n}" if n >= full else f"{n}*"


def _md_table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "|".join("---" if i < 3 else "---:" for i in range(len(header)))
            + "|", *("| " + " | ".join(r) + " |" for r in rows), ""]


def _hover_section(name: str, rows: list[Row], full: int, stored_mode: str) -> list[str]:
    caption, _ = published(name)
    out = [f"### {caption}", ""]
    if name == "hover_seconds":
        rel = _relative(rows, "hover")
        body = []
        for r in rows:
            pr, orr = rel.get((r.scenario, r.algorithm, r.variant), (math.nan, math.nan))
            body.append([r.scenario, r.algorithm, _n(r.n, full), _num(r.published), _num(r.ours), _ratio(r.ratio),
                         _ratio(pr), _ratio(orr), "**gap**" if _gap(r) else ""])
        return out + _md_table(["scenario", "algorithm", "n", "published s", "ours s", "ratio",
                                "published / NSGA-II-KV", "ours / NSGA-II-KV", "> 10%"], body)
    by = {}
    for r in rows:
        by.setdefault((r.scenario, r.algorithm, r.metric, r.statistic), {})[r.variant] = r
    body = []
    for (sc, alg, metric, st), v in by.items():
        a, b = v["paper"], v["distinct"]
        closer = _closer({"paper": a.ratio, "distinct": b.ratio})
        best = a if closer == "paper" else b
        body.append([sc, alg, metric, "mean" if st == "reported" else st, _n(a.n, full), _num(a.published),
                     _num(a.ours), _ratio(a.ratio), _num(b.ours), _ratio(b.ratio), closer,
                     "**gap**" if _gap(best) else ""])
    return out + _md_table(["scenario", "algorithm", "metric", "statistic", "n", "published", "ours, paper mode",
                            "ratio", "ours, distinct", "ratio", "closer", "> 10%"], body)


def _route_section(name: str, rows: list[Row], full: int) -> list[str]:
    caption, _ = published(name)
    out = [f"### {caption}", ""]
    rel = _relative(rows, "route") if name != "route_stability" else {}
    by = {}
    for r in rows:
        by.setdefault((r.scenario, r.algorithm, r.statistic), {})[r.variant] = r
    body = []
    for (sc, alg, st), v in by.items():
        a, b = v["own"], v["normal"]
        cells = [sc, alg, "mean" if st == "reported" else st, f"{_n(a.n, full)} / {_n(b.n, full)}",
                 _num(a.published), _num(a.ours), _ratio(a.ratio), _num(b.ours), _ratio(b.ratio)]
        if rel:
            pa = rel.get((sc, alg, "own"), (math.nan, math.nan))
            pb = rel.get((sc, alg, "normal"), (math.nan, math.nan))
            cells += [_ratio(pa[0]), _ratio(pa[1]), _ratio(pb[1])]
        cells.append("**gap**" if _gap(a) and _gap(b) else "")
        body.append(cells)
    head = ["scenario", "algorithm", "statistic", "n own / normal", "published", "ours, own init", "ratio",
            "ours, normal init", "ratio"]
    if rel:
        head += ["published / PSO-NGDP", "own init / PSO-NGDP", "normal init / PSO-NGDP"]
    return out + _md_table(head + ["> 10%"], body)


def _tour_section(s: Samples, rows: list[Row], full: int) -> list[str]:
    """The straight closed tour through the route stage's input hover points: a lower bound of f3 in that order."""
    pub = {r.scenario: r.published for r in rows if r.algorithm == PROPOSED["route"] and r.variant == "own"}
    ours = {r.scenario: r.ours for r in rows if r.algorithm == PROPOSED["route"] and r.variant == "own"}
    body = []
    for sc in sorted(pub):
        keys = [k for k in s.values if k[0] == "tour as-is" and k[1] == sc]
        if not keys:
            continue
        alg = keys[0][2]
        a, b = describe(s.get("tour as-is", sc, alg)), describe(s.get("tour shortest", sc, alg))
        body.append([sc, alg, _n(a["n"], full), _num(a["mean"]), _num(a["std"]), _num(b["mean"]), _num(b["std"]),
                     _num(pub[sc]), _num(ours[sc])])
    if not body:
        return []
    return ["### Evidence: the tour the route stage starts from", "",
            "Straight closed tour (m) through the CWMS hover points the route stage receives, in the hover "
            "stage's order (as-is, as the protocol flies them) and in the shortest order (`order_tour(..., "
            "\"tsp\")`); over the seeds.  Waypoints only lengthen a tour, so the as-is column is a lower bound "
            "of our f3.", "",
            *_md_table(["scenario", "input", "n", "as-is mean", "as-is std", "shortest mean", "shortest std",
                        "published PSO-NGDP f3", "ours PSO-NGDP f3"], body)]


def relative_fit(rows: list[Row], stage: str = "route") -> dict:
    """variant -> mean |ours / proposed - published / proposed| over the non-proposed algorithms (NaN if none):
    which initialisation reproduces the paper's relative numbers."""
    rel = _relative(rows, stage)
    variants = sorted({k[2] for k in rel})
    # only the cells every variant has, so the variants are compared on the same scenarios
    cells = {(sc, alg) for sc, alg, _ in rel if alg != PROPOSED[stage]
             and all((sc, alg, v) in rel and not math.isnan(rel[(sc, alg, v)][1]) for v in variants)}
    out = {}
    for variant in variants:
        d = [abs(rel[(sc, alg, variant)][1] - rel[(sc, alg, variant)][0]) for sc, alg in cells]
        out[variant] = sum(d) / len(d) if d else math.nan
    return out


def mode_votes(rows: list[Row], algorithm: str | None = None) -> dict:
    """coverage mode -> how many published f1 numbers (means, max, min; of ``algorithm``, or all) it is the
    closer one for."""
    votes = {m: 0 for m in COVERAGE_MODES}
    by = {}
    for r in rows:
        if r.metric == "f1" and r.statistic != "std" and algorithm in (None, r.algorithm):
            by.setdefault((r.table, r.scenario, r.algorithm, r.statistic), {})[r.variant] = r.ratio
    for v in by.values():
        c = _closer(v)
        if c in votes:
            votes[c] += 1
    return votes


def render_markdown(s: Samples, tables: dict, *, prose: str = "") -> str:
    full = max(s.trials.values()) if s.trials else 0
    out = ["# Reproduction: the paper's tables beside ours", "",
           "Generated from a result store by `python -m experiments.reproduction STORE -o docs/reproduction.md "
           "--csv docs/reproduction.csv` (`experiments/reproduction.py`); do not edit by hand.  The published "
           "numbers are `experiments/published/*.csv`; ours are over the seeds the store holds (`n`; `*`: fewer "
           f"than the {full} trials the experiment plans, a partial row).  ratio = ours / published; a ratio "
           f"beyond 1 +- {GAP_FRACTION:g} (in the closer coverage mode, or in both route initialisations) is marked "
           "**gap**; the reasons, with their evidence, follow the tables.", "", "## Store", ""]
    trial_rows = []
    for name in sorted({n for n in s.experiments.values() if n}):
        for kind, c in s.counts[name].items():
            if name != s.experiments["hover"] and kind == "hover":
                continue  # the normal-init experiment's hover trials are the reference run's
            trial_rows.append([name, s.stores[name], kind, str(c["total"]), str(c["ok"]), str(c["failed"]),
                               str(c["pending"])])
    if s.experiments["normal"] is None:
        trial_rows.append(["(no init = normal experiment)", "-", "route", "-", "-", "-", "-"])
    out += _md_table(["experiment", "store", "kind", "total", "ok", "failed", "pending"], trial_rows)
    ref, nrm = s.experiments["hover"], s.experiments["normal"]
    if nrm and nrm != ref and s.scope[nrm] != s.scope[ref]:
        variants, seeds = s.scope[nrm]
        out += [f"The init = normal experiment covers only {', '.join(variants)}, seeds "
                f"{min(seeds)}-{max(seeds)}: a smaller run than the reference one.", ""]
    hover_f1 = [r for n in ("hover_select", "hover_cwms", "hover_tems") for r in tables[n]]
    votes = mode_votes(hover_f1)
    fit = relative_fit(tables["route_f3"])
    out += ["## Summary", "",
            f"- Coverage mode: of the published f1 numbers (means, maxima, minima of tables 'Select', CWMS and "
            f"TEMS), {votes['paper']} are closer to ours counted as the paper counts (a device covered by two "
            f"hover points counts twice) and {votes['distinct']} to ours counted distinctly (the others: both "
            f"counts agree, e.g. K-means, or no value); the hover trials optimised the {s.coverage_mode} count.",
            "- Route initialisation: mean distance between our and the published f3 relative to PSO-NGDP "
            "(table 'PerformancePSONGDP', baselines only, the scenarios both initialisations hold): "
            + ", ".join(f"{v} init {_ratio(d)}" for v, d in fit.items()) + " (smaller is closer).", "",
            "Published f1 numbers (means, maxima, minima) closer to each count, per algorithm:", ""]
    algs = list(dict.fromkeys(r.algorithm for r in hover_f1))
    out += _md_table(["algorithm", "closer in paper mode", "closer distinct"],
                     [[a, str(mode_votes(hover_f1, a)["paper"]), str(mode_votes(hover_f1, a)["distinct"])]
                      for a in algs])
    out += ["## Hover stage (UPAOP)", ""]
    for name in HOVER_TABLES:
        out += _hover_section(name, tables[name], full, s.coverage_mode)
    out += ["## Route stage (UTTOP)", "",
            "own init: each algorithm's own start (the baselines uniform random, as in the textbooks; PSO-NGDP its "
            "Eq. 17 normal start); normal init: every algorithm started as PSO-NGDP is.", ""]
    for name in ROUTE_TABLES:
        out += _route_section(name, tables[name], full)
    out += _tour_section(s, tables["route_f3"], full)
    if prose:
        out += [prose.strip(), ""]
    return "\n".join(out).rstrip() + "\n"


def render_csv(tables: dict) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["table", "scenario", "algorithm", "metric", "statistic", "variant", "n", "ours", "published",
                "ratio"])
    for rows in tables.values():
        for r in rows:
            w.writerow([r.table, r.scenario, r.algorithm, r.metric, r.statistic, r.variant, r.n,
                        "" if math.isnan(r.ours) else repr(r.ours), repr(r.published),
                        "" if math.isnan(r.ratio) else repr(r.ratio)])
    return buf.getvalue()


#: the hand-written part of the page (reasons of the gaps, with their evidence), appended after the tables
PROSE = Path(__file__).with_name("reproduction_notes.md")
#: the MODA sensitivity run's summary (experiments/moda_neighbourhood.py), appended as evidence when present
MODA_EVIDENCE = Path(__file__).parent / "results" / "moda-neighbourhood.md"


def _evidence_text() -> str:
    """The hand-written reasons, then the MODA sensitivity table (its title demoted under the reasons)."""
    parts = [PROSE.read_text(encoding="utf-8")] if PROSE.exists() else []
    if MODA_EVIDENCE.exists():
        text = MODA_EVIDENCE.read_text(encoding="utf-8").strip()
        parts.append("### Evidence: " + text.removeprefix("# ").replace("\n## ", "\n#### "))
    return "\n\n".join(p.strip() for p in parts)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.reproduction", description=__doc__.splitlines()[0])
    p.add_argument("store", help="result store (SQLite) holding the experiments")
    p.add_argument("-o", "--output", default="-", help="markdown page (default: standard output)")
    p.add_argument("--csv", default=None, help="also write every compared number here")
    p.add_argument("--experiment", default="paper", help="hover and own-init route experiment (default paper)")
    p.add_argument("--normal-experiment", default="paper-init-normal",
                   help="route experiment with init = normal (default paper-init-normal; absent: rows left empty)")
    p.add_argument("--normal-store", default=None, help="read the init = normal experiment from this store "
                                                         "(default: STORE)")
    a = p.parse_args(argv)
    try:
        s = collect(a.store, a.experiment, a.normal_experiment, normal_store_path=a.normal_store)
    except ValidationError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    tables = compare(s)
    page = render_markdown(s, tables, prose=_evidence_text())
    if a.output == "-":
        sys.stdout.write(page)
    else:
        write_text_atomic(a.output, page)
        print(f"wrote {a.output}", file=sys.stderr)
    if a.csv:
        write_text_atomic(a.csv, render_csv(tables))
        print(f"wrote {a.csv}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
