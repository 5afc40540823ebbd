"""Experiments at scale (docs/experiments.md): the paper's tables regenerated from trials stored in SQLite.

- :func:`load_experiment` / :func:`parse_experiment`: a TOML definition, validated -> :class:`Experiment`;
- :func:`expand` -> :class:`Trial` list (``hover``, ``route``, ``refine``), keyed by content hashes;
- :func:`run_experiment`: skip stored trials, run the rest on local processes or a Dask cluster, commit each
  finished trial to the :class:`ResultStore` at once;
- :func:`build_report` / :func:`render_report`: the hover-, route- and refine-stage tables with Wilcoxon
  rank-sum p-values and hypervolume, as markdown, CSV or LaTeX, and box plots.

This package composes ``heuristics`` and ``refine`` at run time (like :mod:`wpcn_opt.pipeline`).
"""

from ._definition import (
    HOVER_ALGORITHMS,
    PLACEMENT_ALGORITHMS,
    ROUTE_ALGORITHMS,
    Experiment,
    Trial,
    expand,
    load_experiment,
    parse_experiment,
    trial_key,
)
from ._execute import library_versions, run_trial
from ._report import FORMATS, Report, Table, box_plots, build_report, render_report
from ._runner import DaskSession, RunSummary, dask_session, run_experiment
from ._scenarios import SWEEP_SCENARIO_PARAMS, build_scenario, scenario_label
from ._stats import HV_REF_F2_PER_HOVER_S, describe, front_hypervolume, ranksum_p, signed_rank_p
from ._store import ResultStore

__all__ = [
    "Experiment", "Trial", "load_experiment", "parse_experiment", "expand", "trial_key",
    "HOVER_ALGORITHMS", "PLACEMENT_ALGORITHMS", "ROUTE_ALGORITHMS", "SWEEP_SCENARIO_PARAMS",
    "build_scenario", "scenario_label", "run_trial", "library_versions", "run_experiment", "RunSummary", "DaskSession",
    "dask_session",
    "ResultStore", "build_report", "render_report", "box_plots", "Report", "Table", "FORMATS",
    "HV_REF_F2_PER_HOVER_S", "describe", "front_hypervolume", "ranksum_p", "signed_rank_p",
]
