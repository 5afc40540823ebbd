"""Statistics of the report: mean/std/max/min, front hypervolume (pymoo's HV), Wilcoxon tests (scipy)."""

from __future__ import annotations

import math
import warnings

import numpy as np

__all__ = ["describe", "front_hypervolume", "ranksum_p", "signed_rank_p", "HV_REF_F2_PER_HOVER_S"]

#: hypervolume reference point: f1 = 0 devices and f2 = M x 2000 s, the same fixed point as
#: ``heuristics.upaop.HV_REF_F2_PER_HOVER_S`` (2000 s is above the largest f2 one hover point reaches with the
#: paper's constants); the area is divided by N x M x 2000 s, so in distinct mode 0 <= HV <= 1
HV_REF_F2_PER_HOVER_S = 2000.0


def describe(values) -> dict:
    """``n``, ``mean``, ``std`` (sample, ddof=1; 0 for one value), ``max``, ``min``; NaN when empty."""
    x = np.asarray([v for v in values if v is not None], dtype=float)
    if x.size == 0:
        return {"n": 0, "mean": math.nan, "std": math.nan, "max": math.nan, "min": math.nan}
    return {"n": int(x.size), "mean": float(x.mean()), "std": float(x.std(ddof=1)) if x.size > 1 else 0.0,
            "max": float(x.max()), "min": float(x.min())}


def front_hypervolume(F, n_devices: int, n_hover_points: int,
                      f2_ref_per_hover_s: float = HV_REF_F2_PER_HOVER_S) -> float:
    """Normalised hypervolume of a front ``F`` of ``(-f1, f2)`` rows (both minimised) with pymoo's HV indicator:
    reference point ``(0, M * f2_ref_per_hover_s)``, divided by ``N * M * f2_ref_per_hover_s``.  Points that do
    not dominate the reference point add nothing."""
    from pymoo.indicators.hv import HV

    F = np.asarray(F, dtype=float).reshape(-1, 2)
    ref = np.array([0.0, n_hover_points * f2_ref_per_hover_s])
    F = F[(F < ref).all(axis=1)]
    if len(F) == 0:
        return 0.0
    return float(HV(ref_point=ref)(F)) / (n_devices * ref[1])


def ranksum_p(a, b) -> float:
    """Two-sided Wilcoxon rank-sum p-value (``scipy.stats.ranksums``); NaN if either sample is empty; 1.0
    when both samples are one and the same constant."""
    from scipy.stats import ranksums

    a = np.asarray([v for v in a if v is not None], dtype=float)
    b = np.asarray([v for v in b if v is not None], dtype=float)
    if a.size == 0 or b.size == 0:
        return math.nan
    return float(ranksums(a, b).pvalue)


def signed_rank_p(before, after) -> float:
    """Two-sided Wilcoxon signed-rank p-value of paired samples (``scipy.stats.wilcoxon``); 1.0 when every
    difference is zero, NaN when there are no pairs."""
    from scipy.stats import wilcoxon

    d = np.asarray(after, dtype=float) - np.asarray(before, dtype=float)
    if d.size == 0:
        return math.nan
    if np.all(d == 0):
        return 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return float(wilcoxon(d).pvalue)
