"""Time integrators: formal orders, tolerance control, rejections, the rkf12/pc switch, conservation, restarts.

Orders are measured on the two-body orbit scene (gravity only, G = 1) with fixed
steps: the embedded methods get rtol = atol = 1e30, so every attempt is accepted
and the step is the scene's cap P / steps_per_orbit. The orbit order tests use
e = 0.1: rkf12 propagates its first-order solution, whose error constant is 1/512,
and at e = 0.5 the second-order term still dominates the position error below ~10^4
steps per orbit (measured slopes 0.15-0.7 at 500-2000 steps); at e = 0.1 the
first-order term dominates from ~400 steps.
"""
import copy
import logging
import math

import numpy as np
import pytest

import taichi_sph as ts
from taichi_sph.integrators import INTEGRATORS, RKF12, RKF45, PredictorCorrector, make_integrator
from taichi_sph.integrators import NAMES
from taichi_sph.scene import load_scene
from taichi_sph.run.summary import relative_change

FIXED = dict(rtol=1e30, atol=1e30)


def orbit(integrator, out=None, **kw):
    kw.setdefault("n_snapshots", 1)
    sim = ts.Simulation.from_scene("orbit", integrator=integrator, progress=False, **kw)
    return sim, sim.run(out=out)


def sod(integrator, rtol=None, **kw):
    """Sod n = 100 to t = 0.05; the scene has no rtol parameter, so set it on the Physics."""
    sc = load_scene("sod")
    params = sc.resolve(dict(n=100, t_end=0.05, integrator=integrator, **kw))
    setup = sc.setup(params)
    if rtol is not None:
        setup.physics.rtol = setup.physics.atol = rtol
    sim = ts.Simulation(setup, name="sod", parameters=params, progress=False)
    return sim, sim.run()


def test_registry_matches_parameter_choices():
    assert set(INTEGRATORS) == set(NAMES) == {"leapfrog", "rkf12", "rkf45", "pc", "auto"}
    assert all(cls.name == name for name, cls in INTEGRATORS.items())
    for name in ("rkf12", "rkf45", "pc", "auto"):
        doc = INTEGRATORS[name].__doc__ or ""
        assert ("Fehlberg 1969" in doc or "Benz (1986)" in doc) and "order" in doc.lower(), name


# ------------------------------------------------------------------ tableaus
def _rk_solve(A, B, f, y0, t_end, steps):
    h = t_end / steps
    y = y0
    for _ in range(steps):
        k = []
        for s in range(len(A)):
            k.append(f(y + h * sum(a * kj for a, kj in zip(A[s], k))))
        y = y + h * sum(b * kj for b, kj in zip(B, k))
    return y


@pytest.mark.parametrize("cls, weights, order, steps", [
    (RKF12, RKF12.B, 1, (2560, 5120)),  # error constant 1/512: first order only at fine steps
    (RKF12, tuple(b + e for b, e in zip(RKF12.B, RKF12.E)), 2, (40, 80)),  # the embedded yhat1
    (RKF45, RKF45.B4, 4, (20, 40)),
    (RKF45, RKF45.B5, 5, (80, 160)),
    (PredictorCorrector, PredictorCorrector.B, 2, (20, 40))])
def test_tableau_orders_on_a_scalar_ode(cls, weights, order, steps):
    """The coefficients alone (plain Python): y' = 1 + y^2, y(0) = 0, exact tan t, to t = 1."""
    for row, c in zip(cls.A, getattr(cls, "C", [sum(r) for r in cls.A])):
        assert math.isclose(sum(row), c, abs_tol=1e-15)
    assert math.isclose(sum(weights), 1.0, rel_tol=1e-14) and abs(sum(cls.E)) < 1e-15
    errs = [abs(_rk_solve(cls.A, weights, lambda y: 1.0 + y * y, 0.0, 1.0, k) - math.tan(1.0)) for k in steps]
    assert abs(math.log2(errs[0] / errs[1]) - order) < 0.3, errs


# ------------------------------------------------------------------ orbit
def _one_orbit_fixed_step(sim, steps_per_orbit):
    """Restart ``sim`` from its initial particles and step one orbit at the fixed step P/steps_per_orbit.

    One Simulation serves all step sizes (saves the per-instance kernel compilation).
    """
    setup = sim.setup
    period = setup.notes["period"]
    sim.system.p.load(setup.particles)
    sim.system.physics.dt_max = period / steps_per_orbit
    it = sim.integrator
    accepted0, rejected0 = it.accepted, it.rejected
    it.start()
    t = 0.0
    while t < period * (1 - 1e-12):
        dt = it.step(period - t)
        t = period if dt >= period - t else t + dt
    assert it.accepted - accepted0 == steps_per_orbit and it.rejected == rejected0
    return setup.monitors["error"](sim.particles(), period)["position_error"]


@pytest.mark.parametrize("integrator, steps, order", [
    ("leapfrog", (100, 200), 2),
    ("pc", (100, 200), 2),
    ("rkf12", (400, 800), 1),  # the propagated (first-order) solution
    ("rkf45", (50, 100), 5),  # the propagated fifth-order solution (local extrapolation)
])
def test_fixed_step_order_on_the_orbit(integrator, steps, order):
    sim = ts.Simulation.from_scene("orbit", integrator=integrator, e=0.1, progress=False, **FIXED)
    errs = [_one_orbit_fixed_step(sim, n) for n in steps]
    slope = math.log2(errs[0] / errs[1])
    assert abs(slope - order) < 0.3, (integrator, errs, slope)


def test_rkf45_tight_tolerance_keeps_the_energy():
    """10 orbits at e = 0.5 with the step set by the tolerance (cap P/10): energy to 1e-9.

    The tolerance bounds each step's local error, and the global error is their sum over
    ~4400 steps: rtol = 1e-11 (atol = 0) gives 6.8e-10. At rtol = atol = 1e-10 the energy error
    is 1.6e-8 in 2200 steps -- what Fehlberg's pair gives with this controller in any code (a
    plain numpy RKF45, same norm: 2.0e-8; scipy's Dormand-Prince RK45 at 1e-10: 3.7e-9).
    """
    sim, s = orbit("rkf45", e=0.5, orbits=10, steps_per_orbit=10, rtol=1e-11, atol=0.0)
    assert s["t"] == s["t_end"]
    assert s["error"]["energy_error"] < 1e-9, s["error"]
    assert s["error"]["position_error"] < 3e-7, s["error"]
    c = s["counters"]
    assert 3000 < c["accepted_steps"] < 6000, c
    assert c["force_evaluations"] == 6 * c["accepted_steps"] + 5 * c["rejected_steps"] + 1


def test_rejections_are_counted():
    """A first step of P/10 at a tight tolerance is rejected (and retried) before one is accepted."""
    sim, s = orbit("rkf45", e=0.5, orbits=0.2, steps_per_orbit=10, rtol=1e-10, atol=1e-10, n_snapshots=2)
    c = s["counters"]
    assert c["rejected_steps"] >= 2, c
    # 6 evaluations per accepted step, 5 per rejected attempt, 1 in start()
    assert c["force_evaluations"] == 6 * c["accepted_steps"] + 5 * c["rejected_steps"] + 1
    assert c["dt_proposed"] < 2 * math.pi / 10
    assert s["t"] == s["t_end"] and s["error"]["energy_error"] < 1e-8


# ------------------------------------------------------------------ auto
def test_auto_switches_on_an_eccentric_orbit(caplog, tmp_path):
    """e = 0.9 from periapsis to apoapsis, step cap P/1000, rtol 1e-6: rkf12's tolerance step is
    below the cap near periapsis (pc is cheaper) and above it further out (back to rkf12).
    Each switch is logged, and written to the run's log.txt."""
    caplog.set_level(logging.INFO, logger="taichi_sph.integrators")
    sim, s = orbit("auto", out=tmp_path, e=0.9, orbits=0.5, steps_per_orbit=1000, rtol=1e-6, atol=1e-6)
    c = s["counters"]
    moves = [(e["from"], e["to"]) for e in c["switch_log"]]
    assert ("rkf12", "pc") in moves and ("pc", "rkf12") in moves, c["switch_log"]
    assert c["switches"] == len(c["switch_log"]) >= 2
    times = [e["t"] for e in c["switch_log"]]
    assert times == sorted(times) and 0 < times[0] < s["t_end"]
    assert all(e["reason"] and e["cost_rkf12"] > 0 and e["cost_pc"] > 0 for e in c["switch_log"])
    assert c["steps_rkf12"] + c["steps_pc"] == c["accepted_steps"] == s["steps"]
    assert c["steps_pc"] > 0 and c["steps_rkf12"] > 0 and c["rejected_steps"] >= 1
    # both schemes: 2 evaluations per step (and per rejected rkf12 attempt), plus 1 in start()
    assert c["force_evaluations"] == 2 * c["accepted_steps"] + 2 * c["rejected_steps"] + 1
    logged = [r for r in caplog.records if r.name == "taichi_sph.integrators" and "->" in r.getMessage()]
    assert len(logged) == c["switches"]
    in_file = [line for line in (tmp_path / "log.txt").read_text().splitlines() if "auto: " in line]
    assert len(in_file) == c["switches"] and "rkf12 -> pc" in in_file[0]


def test_auto_on_sod_switches_to_pc_and_completes(caplog):
    """Hydro at rtol 1e-6: rkf12's tolerance step is far below the Courant step, so pc takes over."""
    caplog.set_level(logging.INFO, logger="taichi_sph.integrators")
    sim, s = sod("auto")
    assert s["status"] == "completed" and s["t"] == 0.05
    c = s["counters"]
    assert c["switches"] >= 1 and c["switch_log"][0]["to"] == "pc", c
    assert any("rkf12 -> pc" in r.getMessage() for r in caplog.records)
    assert all(np.isfinite(v) for v in s["error"].values() if isinstance(v, float))
    assert 0 < s["error"]["L1_density"] < 0.05
    assert s["conservation"]["momentum"] < 1e-12, s["conservation"]


# ------------------------------------------------------------------ hydro
@pytest.fixture(scope="module")
def sod_system():
    """One Sod system (n = 100) for all integrators: the hydro kernels compile once."""
    sc = load_scene("sod")
    params = sc.resolve(dict(n=100, t_end=0.05))
    return ts.Simulation(sc.setup(params), name="sod", parameters=params, progress=False)


@pytest.mark.parametrize("integrator, rtol", [
    ("leapfrog", None), ("pc", None),
    # rtol 1e-4: the grad-h solve converges to 1e-4 (SPHHydro.h_tol), so the rates carry noise
    # at that level and a tighter tolerance mostly buys rejections
    ("rkf12", 1e-4), ("rkf45", 1e-4)])
def test_sod_conserves_momentum(sod_system, integrator, rtol):
    """Each integrator from the same initial particles to t = 0.05 (output time hit exactly)."""
    sim = sod_system
    system, setup = sim.system, sim.setup
    system.physics.rtol = system.physics.atol = rtol if rtol is not None else 1e-6
    system.p.load(setup.particles)
    it = make_integrator(integrator, system)
    it.start()
    first = system.diagnostics()
    t, t_end = 0.0, setup.t_end
    while t < t_end * (1 - 1e-12):
        dt = it.step(t_end - t)
        t = t_end if dt >= t_end - t else t + dt
        system.check_finite()
    last = system.diagnostics()
    cons = relative_change(first, last, {k: max(first[k], last[k]) for k in ("momentum_scale",
                                                                            "angular_momentum_scale")})
    assert cons["momentum"] < 1e-12 and cons["mass"] == 0.0, cons
    assert cons["energy"] < 1e-3, cons
    assert 0 < setup.monitors["error"](sim.particles(), t_end)["L1_density"] < 0.05
    c = it.counters()
    assert 0 < c["accepted_steps"] < 200, c  # Courant-limited: ~40 steps


# ------------------------------------------------------------------ restarts
def test_state_restore_continues_bit_identically():
    """auto (hence rkf12 and pc) checkpointed at step 3, while rkf12 adapts its step, and continued
    for 60 steps through a switch to pc and back: the same positions, counters and switches."""
    kw = dict(integrator="auto", e=0.9, steps_per_orbit=1000, rtol=1e-6, atol=1e-6, progress=False)
    a = ts.Simulation.from_scene("orbit", **kw)
    a.integrator.start()
    for _ in range(3):
        a.integrator.step(1.0)
    saved = copy.deepcopy(a.integrator.state())
    particles = {k: v for k, v in a.particles().items() if k in ("x", "v", "m", "h", "id")}
    for _ in range(60):
        a.integrator.step(1.0)

    b = ts.Simulation.from_scene("orbit", **kw)
    b.system.p.load(particles)
    b.integrator.restore(saved)
    b.integrator.start()
    for _ in range(60):
        b.integrator.step(1.0)
    ca, cb = a.integrator.counters(), b.integrator.counters()
    assert [e["to"] for e in ca["switch_log"]] == ["pc", "rkf12"], ca["switch_log"]
    assert np.array_equal(a.particles()["x"], b.particles()["x"])
    assert np.array_equal(a.particles()["v"], b.particles()["v"])
    assert a.integrator.dt_next == b.integrator.dt_next
    for key in ("accepted_steps", "rejected_steps", "switch_log", "mode", "steps_pc", "dt_proposed"):
        assert ca[key] == cb[key], key
    assert cb["force_evaluations"] == ca["force_evaluations"] + 1  # start() re-evaluates the rates once


# ------------------------------------------------------------ outputs' potential
@pytest.mark.parametrize("timestep", ["global", "individual"])
def test_a_step_onto_an_output_brings_its_potential(timestep, monkeypatch):
    """A leapfrog step (or block) that ends on its dt_max, as on an output, computes the potential in
    its own gravity pass, and the diagnostics take it without a second O(N^2) pass; after a host
    write of the particles the potential is computed again. Both against the numpy reference."""
    from taichi_sph.gravity.direct import direct_sum_numpy

    sim = ts.Simulation.from_scene("evrard", n=8, timestep=timestep, progress=False)
    system, integ = sim.system, sim.integrator
    integ.start()
    t, dt_max = 0.0, 0.5 * integ.dt_next  # below every particle's limit: one step (block) that ends on dt_max
    while t < dt_max * (1 - 1e-12):
        t += integ.step(dt_max - t)
    calls = []
    accumulate = system.gravity.accumulate
    monkeypatch.setattr(system.gravity, "accumulate", lambda *a, **kw: calls.append(1) or accumulate(*a, **kw))

    def reference():
        p = system.p.read(("x", "m", "h"))
        return direct_sum_numpy(p["x"], p["m"], p["h"], system.gravity.G, system.physics.gravity_softening)[1]

    np.testing.assert_allclose(system.potential(), reference(), rtol=1e-5)
    assert calls == []
    system.p.write({"x": 1.01 * system.p.get("x")}, system.n)
    np.testing.assert_allclose(system.potential(), reference(), rtol=1e-5)
    assert calls == [1]
