"""The model once: every core model function evaluated on CasADi symbols agrees with its numpy evaluation, the
terrain's symbolic height and its derivatives agree with ``height``/``gradient``, the terrain's bounds hold, and
the evaluator's f2 is the sum the core functions give by hand."""

import zlib

import casadi as ca
import numpy as np
import pytest

import wpcn_opt as w
from wpcn_opt import GaussianHills, Obstacle, RadioParams, Scenario, Terrain, UAVParams

RTOL = 1e-12
RADIO = RadioParams()
UAV = UAVParams()
N = 64


def _rng(seed=0):
    return np.random.default_rng(seed)


def _draw(rng):
    """Random points of every argument kind, in the ranges the stages use."""
    z = rng.uniform(5.0, 20.0, N)
    dxy = rng.uniform(0.0, 20.0, N)
    gain = w.channel_gain(z, np.sqrt(dxy**2 + z**2), RADIO)
    return {"dx": rng.uniform(-20, 20, N), "dy": rng.uniform(-20, 20, N), "z": z, "d": np.sqrt(dxy**2 + z**2),
            "d_any": rng.uniform(0.0, 40.0, N), "pc": rng.uniform(1.0, 3.0, N), "t": rng.uniform(10.0, 500.0, N),
            "theta": rng.uniform(0.0, 90.0, N), "pt": rng.uniform(0.1, 1.0, N), "gain": gain,
            "c": w.snr_per_watt(gain, RADIO), "rate": rng.uniform(5e5, 2e7, N), "v": rng.uniform(0.0, 40.0, N)}


#: (name, function of the drawn arguments, argument names)
CASES = [
    ("squared_distance_m2", w.squared_distance_m2, ("dx", "dy", "z")),
    ("charging_efficiency", lambda d: w.charging_efficiency(d, RADIO, 20.0), ("d_any",)),  # both branches
    ("charging_time_s", lambda d, pc: w.charging_time_s(d, pc, RADIO), ("d", "pc")),
    ("charging_power_for_time_w", lambda d, t: w.charging_power_for_time_w(d, t, RADIO), ("d", "t")),
    ("elevation_angle_deg", w.elevation_angle_deg, ("z", "d")),
    ("los_probability", lambda th: w.los_probability(th, RADIO), ("theta",)),
    ("channel_gain", lambda z, d: w.channel_gain(z, d, RADIO), ("z", "d")),
    ("achievable_rate_bps", lambda pt, g: w.achievable_rate_bps(pt, g, RADIO), ("pt", "gain")),
    ("snr_per_watt", lambda g: w.snr_per_watt(g, RADIO), ("gain",)),
    ("threshold_power_w", lambda c: w.threshold_power_w(c, RADIO), ("c",)),
    ("data_time_s", lambda r: w.data_time_s(r, RADIO), ("rate",)),
    ("pair_data_time_s", lambda c, pt: w.pair_data_time_s(c, pt, RADIO), ("c", "pt")),
    ("propulsion_power_w", lambda v: w.propulsion_power_w(v, UAV), ("v",)),
]


@pytest.mark.parametrize("sym", [ca.SX, ca.MX], ids=["SX", "MX"])
@pytest.mark.parametrize("name,fn,args", CASES, ids=[c[0] for c in CASES])
def test_symbolic_model_matches_numpy(sym, name, fn, args):
    values = _draw(_rng(zlib.crc32(name.encode())))
    xs = [sym.sym(a, N) for a in args]
    expr = fn(*xs)
    assert isinstance(expr, sym), f"{name} did not build a CasADi expression"
    got = np.asarray(ca.Function(name, xs, [expr])(*[values[a] for a in args])).ravel()
    want = np.asarray(fn(*[values[a] for a in args]), float)
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=0.0)


def test_the_two_data_time_forms_and_the_threshold_agree():
    v = _draw(_rng(1))
    np.testing.assert_allclose(w.pair_data_time_s(v["c"], v["pt"], RADIO),
                               w.data_time_s(w.achievable_rate_bps(v["pt"], v["gain"], RADIO), RADIO), rtol=RTOL)
    np.testing.assert_allclose(w.achievable_rate_bps(w.threshold_power_w(v["c"], RADIO), v["gain"], RADIO),
                               RADIO.rate_min_bps, rtol=RTOL)
    # Tc * Pc is the same for every power: charging_power_for_time_w inverts charging_time_s
    np.testing.assert_allclose(w.charging_power_for_time_w(v["d"], w.charging_time_s(v["d"], v["pc"], RADIO), RADIO),
                               v["pc"], rtol=RTOL)


def _random_hills(rng, n=5):
    return GaussianHills([Obstacle(*rng.uniform(0, 100, 2), rng.uniform(0, 30), *rng.uniform(3, 30, 2))
                          for _ in range(n)])


@pytest.fixture(params=["paper-1", "random"])
def terrain(request, paper1):
    return paper1.terrain if request.param == "paper-1" else _random_hills(_rng(7))


@pytest.mark.parametrize("sym", [ca.SX, ca.MX], ids=["SX", "MX"])
def test_symbolic_height_and_its_gradient_match_numpy(sym, terrain):
    rng = _rng(3)
    x, y = rng.uniform(-20, 520, (2, N))
    xs, ys = sym.sym("x", N), sym.sym("y", N)
    h = terrain.height_symbolic(xs, ys)
    f = ca.Function("ob", [xs, ys], [h, ca.diag(ca.jacobian(h, xs)), ca.diag(ca.jacobian(h, ys))])
    hv, gx, gy = (np.asarray(r).ravel() for r in f(x, y))
    np.testing.assert_allclose(hv, terrain.height(x, y), rtol=RTOL, atol=1e-300)
    want_x, want_y = terrain.gradient(x, y)
    scale = np.abs(want_x) + np.abs(want_y)  # the two partials share one scale (RTOL of the larger one)
    assert np.all(np.abs(gx - want_x) <= RTOL * scale) and np.all(np.abs(gy - want_y) <= RTOL * scale)


def _second_directional(terrain, x, y, ux, uy, h=1e-3):
    f = terrain.height
    return (f(x + h * ux, y + h * uy) - 2.0 * f(x, y) + f(x - h * ux, y - h * uy)) / h**2


# tight: the least ratio of measured to bound expected (the plane bound sums every hill's peak curvature)
@pytest.mark.parametrize("box,tight", [(None, 0.1), (((0.0, 500.0), (0.0, 500.0)), 0.5),
                                       (((150.0, 260.0), (40.0, 90.0)), 0.5)], ids=["plane", "area", "small-box"])
def test_curvature_bound_bounds_second_directional_derivatives(paper1, box, tight):
    ter = paper1.terrain
    kappa = ter.curvature_bound(box)
    rng = _rng(4)
    (x0, x1), (y0, y1) = box or ((-100.0, 600.0), (-100.0, 600.0))
    x, y = rng.uniform(x0, x1, 20000), rng.uniform(y0, y1, 20000)
    hills = np.array([[o.x, o.y] for o in paper1.obstacles])
    inside = (hills[:, 0] >= x0) & (hills[:, 0] <= x1) & (hills[:, 1] >= y0) & (hills[:, 1] <= y1)
    x, y = np.r_[x, hills[inside, 0]], np.r_[y, hills[inside, 1]]   # the peaks: where a hill curves most
    phi = rng.uniform(0, np.pi, x.size)
    worst = np.abs(_second_directional(ter, x, y, np.cos(phi), np.sin(phi))).max()
    for ux, uy in ((1.0, 0.0), (0.0, 1.0)):
        worst = max(worst, np.abs(_second_directional(ter, x, y, ux, uy)).max())
    assert worst <= kappa + 1e-6
    assert worst >= tight * kappa    # not vacuous: the bound is within a small factor of what is measured


def test_curvature_bound_of_one_hill_is_tight_over_the_plane():
    ter = GaussianHills([Obstacle(10.0, 20.0, 8.0, 5.0, 9.0)])
    assert ter.curvature_bound() == pytest.approx(2 * 8.0 / 5.0**2)
    assert abs(_second_directional(ter, 10.0, 20.0, 1.0, 0.0)) == pytest.approx(ter.curvature_bound(), rel=1e-5)
    assert GaussianHills([]).curvature_bound(((0, 1), (0, 1))) == 0.0


@pytest.mark.parametrize("seed,hills,blocks_at_once", [(0, 9, None), (2, 40, 1)])
def test_box_curvature_bound_prunes_blocks_without_changing_the_maximum(monkeypatch, seed, hills, blocks_at_once):
    """The block-pruned box bound is bit for bit the maximum of the pointwise sum over every node of the grid
    (the sweep it replaces), on random hills and boxes, some narrower than a block or not a multiple of one;
    with 40 equal hills, tested one block at a time, the maximum lies where several hills overlap, not in the
    block of the largest bound, so a bound that prunes too much is caught."""
    from wpcn_opt.core import _terrain

    rng = _rng(40 + seed)
    if hills == 9:
        obstacles = [Obstacle(*rng.uniform(0, 500, 2), rng.uniform(5, 25), *rng.uniform(8, 60, 2)) for _ in range(9)]
    else:
        obstacles = [Obstacle(*rng.uniform(0, 500, 2), 10.0, 30.0, 30.0) for _ in range(hills)]
    if blocks_at_once is not None:
        monkeypatch.setattr(_terrain, "_CURVATURE_BLOCKS_AT_ONCE", blocks_at_once)
    ter = GaussianHills(obstacles)
    table = np.array(ter.key())
    boxes = [((0.0, 500.0), (0.0, 500.0), 1.0), ((-3.0, 503.0), (-3.0, 503.0), 1.0),
             tuple(np.sort(rng.uniform(0, 500, (2, 2)), axis=1)) + (0.7,), ((100.0, 107.0), (20.0, 300.0), 1.0)]
    for (x0, x1), (y0, y1), step in (boxes if hills == 9 else [((0.0, 500.0), (0.0, 500.0), 2.0)]):
        xs = np.arange(x0, x1 + step, step)
        ys = np.arange(y0, y1 + step, step)
        gx, gy = np.meshgrid(xs, ys)
        sweep = float(_terrain._hill_hessian_sums(table, gx.ravel(), gy.ravel()).max())
        lip = float((6.0 * table[:, 2] / table[:, 3:].min(1) ** 3).sum())
        _terrain._box_curvature.cache_clear()
        got = ter.curvature_bound(((x0, x1), (y0, y1)), step_m=step)
        assert got == min(ter.curvature_bound(), sweep + lip * step / np.sqrt(2.0))
        # what the pruning rests on: every block's bound is above every sum in the block
        b = 8
        bounds = _terrain._block_bounds(table, xs, ys, b).reshape(-(-xs.size // b), -(-ys.size // b))
        sums = _terrain._hill_hessian_sums(table, gx.ravel(), gy.ravel()).reshape(ys.size, xs.size)
        for i in range(0, xs.size, b):
            for j in range(0, ys.size, b):
                assert sums[j:j + b, i:i + b].max() <= bounds[i // b, j // b] * (1 + 1e-12)


def test_sagitta_dip_bounds_what_the_terrain_hides_between_samples(paper1):
    ter = paper1.terrain
    kappa = ter.curvature_bound(((0.0, 500.0), (0.0, 500.0)))
    rng = _rng(5)
    h = 6.0
    a = rng.uniform(20, 480, (4000, 2))
    phi = rng.uniform(0, 2 * np.pi, 4000)
    b = a + h * np.column_stack([np.cos(phi), np.sin(phi)])
    t = np.linspace(0, 1, 61)[:, None]
    p = a[None] + t[..., None] * (b - a)[None]
    line = ter.height(*a.T)[None] + t * (ter.height(*b.T) - ter.height(*a.T))[None]
    rise = (ter.height(p[..., 0], p[..., 1]) - line).max()
    assert rise <= w.sagitta_dip_m(kappa, h)
    assert w.sagitta_dip_m(kappa, 3.0, 4.0) == w.sagitta_dip_m(kappa, 5.0)


@pytest.mark.parametrize("resolution_m", [1.0, 3.0])
def test_mesh_error_bound_holds_at_random_points(paper1, resolution_m):
    ter = paper1.terrain
    mesh = ter.mesh(resolution_m, ((100.0, 300.0), (150.0, 350.0)), cutoff_m=0.5)
    assert mesh.triangles.shape[1] == 3 and mesh.triangles.size
    assert mesh.measured_error_m <= mesh.error_bound_m
    rng = _rng(6)
    tri = mesh.vertices[mesh.triangles[rng.integers(0, len(mesh.triangles), 50000)]]   # (S, 3, 3)
    w = rng.dirichlet(np.ones(3), 50000)
    p = (w[..., None] * tri).sum(1)
    err = np.abs(p[:, 2] - ter.height(p[:, 0], p[:, 1]))
    assert err.max() <= mesh.error_bound_m
    assert err.max() >= 0.1 * mesh.error_bound_m   # the bound is not vacuous
    # the cutoff keeps exactly the triangles with a vertex at or above it
    assert (tri[..., 2].max(1) >= 0.5).all()


def test_terrain_is_an_interface_with_value_semantics(paper1):
    with pytest.raises(TypeError):
        Terrain()
    a, b = paper1.terrain, GaussianHills(paper1.obstacles)
    assert a == b and hash(a) == hash(b) and a != GaussianHills(paper1.obstacles[:-1])
    assert a.to_dict()["obstacles"] == [o.to_dict() for o in paper1.obstacles]
    assert isinstance(paper1.terrain, Terrain)


@pytest.mark.parametrize("mode", ["paper", "distinct"])
def test_evaluator_f2_is_the_hand_sum_of_the_core_functions(mode):
    rng = _rng(8)
    sc = Scenario(name="hand", devices_m=rng.uniform(0, 60, (40, 2)), n_hover_points=4,
                  area_x_m=(0.0, 60.0), area_y_m=(0.0, 60.0))
    q = np.column_stack([rng.uniform(0, 60, (4, 2)), rng.uniform(5, 20, 4)])
    pc, pt = rng.uniform(1, 3, 4), rng.uniform(0.1, 1, 40)
    r = sc.radio
    gains = {}
    for j in range(4):
        for i in range(40):
            dx, dy = sc.devices_m[i] - q[j, :2]
            d = float(np.sqrt(w.squared_distance_m2(dx, dy, q[j, 2])))
            g = float(w.channel_gain(q[j, 2], d, r))
            if d <= sc.coverage_radius_m and w.achievable_rate_bps(pt[i], g, r) >= r.rate_min_bps:
                gains[j, i] = (d, g)
    if mode == "distinct":   # each device at its best-gain hover point (ties: the lower index)
        best = {}
        for (j, i), (_, g) in sorted(gains.items()):
            if i not in best or g > gains[best[i], i][1]:
                best[i] = j
        gains = {(j, i): v for (j, i), v in gains.items() if best[i] == j}
    f2 = 0.0
    for j in range(4):
        served = [(d, g, i) for (jj, i), (d, g) in gains.items() if jj == j]
        if not served:
            f2 += sc.penalty_s
            continue
        tc = w.charging_time_s(max(d for d, _, _ in served), pc[j], r)
        tdc = sum(w.data_time_s(w.achievable_rate_bps(pt[i], g, r), r) for _, g, i in served)
        f2 += max(tc, tdc) + abs(tc - tdc)
    ev = w.evaluate_hover(sc, q, pc, pt, coverage_mode=mode)
    assert len(gains) > 5
    assert ev.f2[0] == pytest.approx(f2, rel=RTOL)
    assert ev.f1[0] == len(gains)
