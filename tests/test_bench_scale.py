"""The growth measurement of benchmarks/bench_scale.py: local slopes by least squares over a sweep's last points."""

import importlib.util
import math
from pathlib import Path

import pytest


@pytest.fixture(scope="module")
def bench():
    path = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_scale.py"
    spec = importlib.util.spec_from_file_location("bench_scale", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _rows(ms, seconds):
    return [{"kind": "hover", "N": 30000, "M": m, "stage_seconds": {"order": t, "refine": 1.0}}
            for m, t in zip(ms, seconds)]


def test_local_slope_is_the_least_squares_fit_over_the_last_points(bench):
    ms = (20, 60, 180, 500, 1000)
    loc = bench._local_slopes(_rows(ms, [0.001 * m ** 1.5 for m in ms]))["hover"]
    assert (loc["from"], loc["to"], loc["points"]) == (180, 1000, 3) and bench.LOCAL_POINTS == 3
    assert loc["slopes"]["order"] == pytest.approx(1.5) and loc["slopes"]["refine"] == pytest.approx(0.0, abs=1e-12)
    # one slow point among the last three moves the fit by a third of what it moves the two-point slope
    noisy = [0.001 * m ** 1.5 for m in ms]
    noisy[-2] *= 1.5
    two_point = math.log(noisy[-1] / noisy[-2]) / math.log(1000 / 500)
    fit = bench._local_slopes(_rows(ms, noisy))["hover"]["slopes"]["order"]
    assert abs(fit - 1.5) < 0.5 * abs(two_point - 1.5)
