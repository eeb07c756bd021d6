"""SPH hydrodynamics end to end (taichi_sph.Simulation, taichi_sph.hydro).

* Sod shock tube (scenes/sod.py): conservation at n=200, L1 density converging
  over n = 100, 200, 400 and <= 0.01 at the default n=400, determinism, the 3D
  tube at low resolution.
* A random 3D periodic cloud (ideal gas, viscosity on, no gravity): one rates()
  evaluation conserves momentum and total energy to round-off (each pair term
  is antisymmetric), and every particle satisfies the grad-h constraint
  rho_i h_i^d = m_i eta^d.

Each Sod run compiles its own kernels (new fields), so runs are shared between
tests through module-scoped fixtures. The runtime's precision is the session's
(``TAICHI_SPH_PRECISION``, f64 by default); in f32 the round-off bounds widen to
the reals' rounding (:func:`rounding`).
"""
import numpy as np
import pytest

import taichi_sph as ts
from taichi_sph import backend
from taichi_sph.eos.ideal_gas import IdealGas


def rounding(tol: float) -> float:
    """``tol`` in float64 runs; in float32 runs (``TAICHI_SPH_PRECISION=f32``) at least 1e-5, the
    reach of the reals' rounding (6e-8 per operation) through a sum or a run."""
    return tol if backend.current().precision == "f64" else max(tol, 1e-5)


SOD_RESOLUTIONS = (100, 200, 400)


def run_sod(**overrides):
    sim = ts.Simulation.from_scene("sod", progress=False, **overrides)
    summary = sim.run()
    return sim, summary


@pytest.fixture(scope="module")
def sod_runs():
    """Sod at each resolution (default t_end = 0.2), keyed by n: (summary, final particle arrays)."""
    runs = {}
    for n in SOD_RESOLUTIONS:
        sim, summary = run_sod(n=n)
        runs[n] = (summary, sim.particles(), sim)
    return runs


# ----------------------------------------------------------------------- Sod
def test_sod_conservation(sod_runs):
    summary, _, _ = sod_runs[200]
    assert summary["status"] == "completed"
    assert summary["t"] == pytest.approx(0.2, rel=1e-12)
    cons = summary["conservation"]
    assert cons["mass"] == 0.0
    assert cons["energy"] < 5e-3, cons
    assert cons["momentum"] < rounding(1e-12), cons


def test_sod_l1_density_converges(sod_runs):
    l1 = [sod_runs[n][0]["error"]["L1_density"] for n in SOD_RESOLUTIONS]
    assert all(np.isfinite(l1)), l1
    assert l1[0] > l1[1] > l1[2], f"L1 density not decreasing with n={SOD_RESOLUTIONS}: {l1}"
    assert l1[2] <= 0.01, f"L1 density {l1[2]:.4g} at the default n=400 exceeds 0.01"
    # the other metrics are finite and small too
    err = sod_runs[400][0]["error"]
    assert err["L1_velocity"] < 0.05 and err["L1_pressure"] < 0.05, err


def test_sod_default_resolution_is_400(sod_runs):
    params = ts.load_scene("sod").resolve({})
    assert params["n"] == 400
    assert sod_runs[400][0]["parameters"]["n"] == 400


def test_grad_h_constraint_after_sod(sod_runs):
    """The final state comes from a converged density pass: rho h = m eta (1D) to 1e-4."""
    _, p, sim = sod_runs[200]
    eta = sim.system.eta
    ratio = p["rho"] * p["h"] / (p["m"] * eta)
    assert np.max(np.abs(ratio - 1.0)) <= 1e-4 * (1 + 1e-9)
    assert np.all(p["h_done"] == 1)


def test_sod_is_deterministic(sod_runs):
    """The same set-up run again gives bit-identical final arrays."""
    summary1, p1, _ = sod_runs[100]
    sim2, summary2 = run_sod(n=100)  # a second Simulation: new fields, new kernels
    p2 = sim2.particles()
    assert summary2["steps"] == summary1["steps"]
    assert set(p1) == set(p2)
    for name in p1:
        assert p1[name].tobytes() == p2[name].tobytes(), f"field {name} differs between identical runs"
    assert summary1["error"] == summary2["error"]
    assert summary1["conservation"] == summary2["conservation"]


def test_sod_3d_runs():
    sim, summary = run_sod(dim=3, n=30, t_end=0.05)
    assert summary["status"] == "completed" and summary["dim"] == 3
    assert summary["t"] == pytest.approx(0.05, rel=1e-12)
    assert summary["steps"] > 0
    err = summary["error"]
    for key in ("L1_density", "L1_velocity", "L1_pressure"):
        assert np.isfinite(err[key]), err
    assert err["L1_density"] < 0.1, err  # coarse, but not nonsense
    cons = summary["conservation"]
    assert cons["momentum"] < rounding(1e-10) and cons["energy"] < 5e-3, cons
    assert "periodic" in summary["modules"]


# --------------------------------------------------------------- random cloud
ETA = 1.2


def make_cloud(newton_iterations=None, courant_form="monaghan", courant=0.3, neighbour_list=True):
    """1000 particles at random positions in a periodic unit box, random masses, velocities, energies;
    the rates evaluated once (``newton_iterations``: the h solve's Newton steps before bisection;
    ``courant_form``, ``courant``: the hydro time-step limit; ``neighbour_list=False``: every gather
    from the grid)."""
    rng = np.random.default_rng(2024)
    n = 1000
    m = rng.uniform(0.5, 1.5, n) / n
    particles = {
        "x": rng.uniform(0.0, 1.0, (n, 3)),
        "v": rng.normal(size=(n, 3)),
        "m": m,
        "h": ETA * m ** (1 / 3) * rng.uniform(0.7, 1.4, n),  # a poor first guess on purpose
        "u": rng.uniform(0.5, 2.0, n),
    }
    physics = ts.Physics(dim=3, eos=IdealGas(5.0 / 3.0), eta=ETA, box=(1.0, 1.0, 1.0),
                         viscosity=ts.hydro.Viscosity(alpha=1.0, beta=2.0, balsara=True),
                         courant_form=courant_form, courant=courant)
    assert not physics.gravity_softening
    sim = ts.Simulation(ts.Setup(physics=physics, particles=particles, t_end=0.1), progress=False)
    hyd = sim.system.hydro
    if newton_iterations is not None:
        hyd.newton_iterations = newton_iterations
    if not neighbour_list:  # no particle listed: every one overflowed, as far as the passes know

        def no_lists(n):
            hyd.pairs.clear(n)
            hyd.overflowed = n

        hyd.list_neighbours = no_lists
        hyd.pairs.relist_marked = lambda *args: 0
    sim.system.rates()
    return sim, sim.particles()


@pytest.fixture(scope="module")
def cloud():
    return make_cloud()


def test_cloud_momentum_conserved(cloud):
    _, p = cloud
    ma = p["m"][:, None] * p["a"]
    scale = np.sum(np.linalg.norm(ma, axis=1))
    assert scale > 0
    total = np.linalg.norm(ma.sum(axis=0))
    assert total / scale < rounding(1e-12), total / scale


def test_cloud_energy_rate_zero(cloud):
    """d/dt sum m (v^2/2 + u) = sum m (v.a + du/dt) = 0 for the discrete equations."""
    _, p = cloud
    terms = p["m"] * (np.sum(p["v"] * p["a"], axis=1) + p["dudt"])
    scale = np.sum(np.abs(p["m"] * np.sum(p["v"] * p["a"], axis=1))) + np.sum(np.abs(p["m"] * p["dudt"]))
    assert scale > 0
    assert abs(terms.sum()) / scale < rounding(1e-10), abs(terms.sum()) / scale
    # the viscosity was active (approaching pairs with random velocities): du/dt has both signs' sources
    assert np.any(p["vsig"] > 0)


def test_cloud_grad_h_constraint(cloud):
    sim, p = cloud
    ratio = p["rho"] * p["h"] ** 3 / (p["m"] * ETA**3)
    assert np.all(p["h_done"] == 1)
    assert sim.system.hydro.n_capped == 0
    assert np.max(np.abs(ratio - 1.0)) <= 1e-4 * (1 + 1e-9), np.max(np.abs(ratio - 1.0))
    # Omega is positive and near 1; every particle has a reasonable neighbour count
    assert np.all(p["omega"] > 0.3)
    assert p["n_ngb"].min() >= 10


def test_cloud_density_matches_brute_force(cloud):
    """rho_i = sum_j m_j W(|x_i - x_j|, h_i) (minimum image), summed in numpy from the converged h."""
    sim, p = cloud
    x, m, h = p["x"], p["m"], p["h"]
    d = x[:, None, :] - x[None, :, :]
    d -= np.round(d)
    q = np.sqrt(np.sum(d * d, axis=-1)) / h[:, None]
    f = np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2, 0.25 * (2 - q) ** 3, 0.0))
    rho = np.sum(m[None, :] * f, axis=1) / (np.pi * h**3)
    np.testing.assert_allclose(p["rho"], rho, rtol=rounding(1e-12))


def test_neighbour_list_gives_the_grid_gathers_rates(cloud):
    """The rates from the neighbour list equal those gathered from the grid (the same pairs, summed
    in the same order but where a row's cells differ): a poor first guess of h moves many h beyond
    the list's skin during the solve, so those particles are listed again, and all at the end."""
    _, p = cloud
    _, q = make_cloud(neighbour_list=False)
    for name in ("h", "rho", "omega", "divv", "curlv", "a", "dudt", "vsig"):
        np.testing.assert_allclose(p[name], q[name], rtol=rounding(1e-12), atol=rounding(1e-12) * np.abs(q[name]).max(),
                                   err_msg=name)
    np.testing.assert_array_equal(p["n_ngb"], q["n_ngb"])


def test_the_h_solve_rebins_and_relists_for_grown_h(cloud, monkeypatch):
    """The poor first guess takes both of the density passes' checks: some supports outgrow their grid
    level (the grid is rebuilt) and some h leave their list's skin (listed again), with the same rates
    as the fixture's (a test of the checks' counts, which come back from the passes' kernel)."""
    from taichi_sph.neighbours import hash_grid, pair_list

    calls = {"rebuild": 0, "relist": 0}

    def counted(cls, name, key):
        original = getattr(cls, name)

        def wrapper(self, *args, **kwargs):
            calls[key] += 1
            return original(self, *args, **kwargs)

        monkeypatch.setattr(cls, name, wrapper)

    counted(hash_grid.NeighbourSearch, "rebuild", "rebuild")
    counted(pair_list.NeighbourList, "relist_marked", "relist")
    _, q = make_cloud()
    assert calls["rebuild"] >= 2 and calls["relist"] >= 1, calls  # the first build, then at least one more
    _, p = cloud
    for name in ("h", "rho", "a", "dudt"):
        np.testing.assert_array_equal(p[name], q[name], err_msg=name)


def test_neighbour_list_holds_every_pair_in_support(cloud):
    """Each particle's list (where it fitted) has every j within max(H_i, H_j) at the final h, and
    nothing twice."""
    sim, p = cloud
    pairs = sim.system.hydro.pairs
    count = pairs.count.to_numpy()[:len(p["h"])]
    entries = pairs.entries.to_numpy().reshape(-1, pairs.slots + 1)
    _, near, _ = _pair_table(p)
    listed = 0
    for i in np.flatnonzero(count <= pairs.slots):
        mine = entries[i, :count[i]]
        assert len(set(mine)) == len(mine)
        assert set(np.flatnonzero(near[i])) <= set(mine), i
        listed += 1
    assert listed > 0.9 * len(count)


def test_overflowing_lists_fall_back_to_the_grid(cloud, monkeypatch):
    """With 8 slots every particle's neighbours overflow its list: the rates are the grid's."""
    import taichi_sph.hydro.sph as sph

    monkeypatch.setattr(sph, "list_slots", lambda *a, **k: 8)
    sim, q = make_cloud()
    assert np.all(sim.system.hydro.pairs.count.to_numpy()[:len(q["h"])] == 9)
    _, p = cloud
    for name in ("rho", "a", "dudt"):
        np.testing.assert_allclose(p[name], q[name], rtol=rounding(1e-12), atol=rounding(1e-12) * np.abs(q[name]).max(),
                                   err_msg=name)


def _pair_table(p):
    """Minimum-image separations, distances, the pairs within max(H_i, H_j) and v_ij . r_ij / r_ij."""
    x, v, h = p["x"], p["v"], p["h"]
    d = x[:, None, :] - x[None, :, :]
    d -= np.round(d)
    r = np.sqrt(np.sum(d * d, axis=-1))
    near = (r > 0) & (r < 2.0 * np.maximum(h[:, None], h[None, :]))
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.sum((v[:, None, :] - v[None, :, :]) * d, axis=-1) / r
    return r, near, w


def _accel_dt(p):
    return 0.3 * np.sqrt(p["h"] / np.linalg.norm(p["a"], axis=1))


def test_monaghan_courant_matches_brute_force(cloud):
    """vsig_i = max over approaching neighbours of -mu_ij, mu_ij = h_ij w_ij r_ij / (r_ij^2 + 0.01 h_ij^2),
    and dt_i = min(0.3 h / (c + 1.2 (alpha c + beta vsig)), 0.3 sqrt(h / |a|)) (Monaghan 1992)."""
    sim, p = cloud
    r, near, w = _pair_table(p)
    hij = 0.5 * (p["h"][:, None] + p["h"][None, :])
    mu = np.where(near & (w < 0), hij * w * r / (r * r + 0.01 * hij * hij), 0.0)
    vsig = np.max(-mu, axis=1)
    np.testing.assert_allclose(p["vsig"], vsig, rtol=rounding(1e-12), atol=rounding(1e-14))
    sim.system.timestep()
    c = p["cs"]
    dt = np.minimum(0.3 * p["h"] / (c + 1.2 * (c + 2.0 * vsig)), _accel_dt(p))
    np.testing.assert_allclose(sim.system.p.get("dt_i"), dt, rtol=rounding(1e-12))


def test_signal_velocity_courant_matches_brute_force():
    """SWIFT's CFL condition: vsig_i = max_j (c_i + c_j - 3 min(0, w_ij)) over the neighbours within
    max(H_i, H_j), dt_i = min(2 C H_i / vsig_i, 0.3 sqrt(h / |a|)), H = 2h (cubic spline), C = 0.2."""
    sim, p = make_cloud(courant_form="signal_velocity", courant=0.2)
    r, near, w = _pair_table(p)
    c = p["cs"]
    vsig = np.max(np.where(near, c[:, None] + c[None, :] - 3.0 * np.minimum(w, 0.0), 0.0), axis=1)
    assert np.all(vsig > 0)
    np.testing.assert_allclose(p["vsig"], vsig, rtol=rounding(1e-12))
    sim.system.timestep()
    dt = np.minimum(2.0 * 0.2 * 2.0 * p["h"] / vsig, _accel_dt(p))
    np.testing.assert_allclose(sim.system.p.get("dt_i"), dt, rtol=rounding(1e-12))


def test_cloud_rates_deterministic(cloud):
    """Evaluating the rates again on the same state and grid gives bit-identical a and du/dt.

    (The fixture's first evaluation is not compared: it binned with cells sized by the poor
    initial h, and a different cell layout changes the summation order, so the last bits
    of rho and a differ. Same input, same history: same bits.)
    """
    sim, _ = cloud
    sim.system.rates()
    p = sim.particles()
    sim.system.rates()
    q = sim.particles()
    for name in ("a", "dudt", "rho", "h", "omega", "divv", "curlv"):
        assert p[name].tobytes() == q[name].tobytes(), name


def test_bisection_safeguard_finds_the_same_smoothing_lengths(cloud):
    """The h solve with bisection from the first bracketed iterate (no Newton steps after the bracket
    closes) meets the same constraint rho h^3 = m eta^3 and lands on the Newton solution's h."""
    _, newton = cloud
    sim, p = make_cloud(newton_iterations=0)
    assert np.all(p["h_done"] == 1)
    ratio = p["rho"] * p["h"] ** 3 / (p["m"] * ETA**3)
    assert np.max(np.abs(ratio - 1.0)) <= 1e-4 * (1 + 1e-9)
    np.testing.assert_allclose(p["h"], newton["h"], rtol=3e-4)  # both within the solve tolerance
