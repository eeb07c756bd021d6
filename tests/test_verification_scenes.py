"""Short runs of the verification scenes: scenes/noh.py, gresho.py, evrard.py, toro.py.

Each run is small (a few hundred to ~2000 particles, a short t_end) and shared
between tests through module-scoped fixtures. The thresholds were set from the
values measured at exactly these parameters (f64, CPU), with a margin; the
measured values are quoted next to each threshold. They check that a run
completes without NaN, conserves energy, and that its errors against the exact
solution are finite and of the size expected at this resolution: they are
smoke tests of the scenes and their metrics, not convergence studies. The same
runs in f32 (the GPU precision, in one subprocess: this session's runtime is
f64) must give the same errors to a few 1e-4.
"""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import taichi_sph as ts
from taichi_sph import backend

pytestmark = pytest.mark.skipif(backend.current().precision != "f64", reason="tolerances are for f64")


def run(scene, **overrides):
    sim = ts.Simulation.from_scene(scene, progress=False, **overrides)
    summary = sim.run()
    return summary, sim.particles(), sim


def assert_completed(summary, t_end):
    assert summary["status"] == "completed", summary.get("failure")
    assert summary["t"] == pytest.approx(t_end, rel=1e-12)
    assert summary["conservation"]["mass"] == 0.0


def all_finite(particles):
    return all(np.all(np.isfinite(v)) for v in particles.values() if np.issubdtype(np.asarray(v).dtype, np.floating))


# ------------------------------------------------------------------------ Noh
@pytest.fixture(scope="module")
def noh_2d():
    return run("noh", dim=2, n=40, t_end=0.6, n_snapshots=2)


def test_noh_2d_post_shock_state(noh_2d):
    summary, p, _ = noh_2d
    assert_completed(summary, 0.6)
    assert all_finite(p)
    cons = summary["conservation"]
    assert cons["energy"] < 5e-4, cons  # measured 1.2e-4
    assert cons["momentum"] < 1e-10, cons
    err = summary["error"]
    assert err["post_shock_density_exact"] == pytest.approx(16.0)
    assert err["shock_radius_exact"] == pytest.approx(0.2)
    assert err["post_shock_density_rel_error"] < 0.3, err  # measured 0.19 (12.97 vs 16)
    assert err["shock_radius_rel_error"] < 0.25, err  # measured 0.18 (0.236 vs 0.2; 0.212 at n=100)
    assert 0.0 < err["L1_density"] < 6.0, err  # measured 4.1
    assert err["L1_velocity"] < 0.4, err  # measured 0.25
    # wall heating: a density dip and excess internal energy at the centre (measured 0.35 and 4.1)
    assert 0.0 < err["central_density_ratio"] < 1.2 and err["central_u_ratio"] > 0.0, err
    assert err["measure_radius"] == pytest.approx(0.75 * 0.4)


def test_noh_3d_short_run():
    """The default dimension, coarse and short (post-shock region unresolved): conservation and finiteness only."""
    summary, p, _ = run("noh", n=16, t_end=0.3, n_snapshots=1)
    assert_completed(summary, 0.3)
    assert summary["dim"] == 3
    assert all_finite(p)
    assert summary["conservation"]["energy"] < 2e-4, summary["conservation"]  # measured 5.5e-5
    err = summary["error"]
    assert err["post_shock_density_exact"] == pytest.approx(64.0)
    assert all(math.isfinite(err[k]) for k in ("L1_density", "L1_velocity", "post_shock_density"))
    # the inflow ahead of the shock is the exact one: rho = (1 + t/r)^2 at r = 0.5 is 2.56
    r = np.linalg.norm(p["x"], axis=1)
    shell = (r > 0.45) & (r < 0.5)
    exact = np.mean((1.0 + 0.3 / r[shell]) ** 2)
    assert np.mean(p["rho"][shell]) == pytest.approx(exact, rel=0.05)


# --------------------------------------------------------------------- Gresho
@pytest.fixture(scope="module")
def gresho():
    return run("gresho", n=24, t_end=0.2, n_snapshots=2)


def test_gresho_vortex_stays(gresho):
    summary, p, _ = gresho
    assert_completed(summary, 0.2)
    assert all_finite(p)
    assert summary["conservation"]["energy"] < 5e-6, summary["conservation"]  # measured 1.05e-6
    assert "viscosity_balsara" in summary["modules"] and "periodic" in summary["modules"]
    history = summary["error_history"]
    assert [h["time"] for h in history] == pytest.approx([0.0, 0.1, 0.2])
    assert history[0]["L1_v_phi"] < 1e-12  # the exact field on the lattice
    err = summary["error"]
    assert 0.0 < err["L1_v_phi"] < 0.1, err  # measured 0.067
    assert err["L1_v_phi_vortex"] < 0.15, err  # measured 0.10
    assert err["L1_density"] < 0.02, err  # measured 0.007
    assert 0.75 < err["peak_v_phi"] <= 1.05, err  # measured 0.87 (exact 1)


# --------------------------------------------------------------------- Evrard
@pytest.fixture(scope="module")
def evrard():
    return run("evrard", n=12, t_end=0.3, n_snapshots=2)


def test_evrard_initial_potential_energy(evrard):
    summary, _, _ = evrard
    err = summary["error"]
    # W0 = -(2/3) G M^2 / R; softening makes the discrete value less negative (measured -0.6511, 2.3%)
    assert err["initial_potential_energy"] == pytest.approx(-2.0 / 3.0, rel=0.035)
    assert summary["diagnostics"][0]["potential_energy"] == pytest.approx(err["initial_potential_energy"], rel=1e-12)
    assert summary["diagnostics"][0]["internal_energy"] == pytest.approx(0.05, rel=1e-12)


def test_evrard_collapse_conserves_energy(evrard):
    summary, p, _ = evrard
    assert_completed(summary, 0.3)
    assert all_finite(p)
    assert "gravity" in summary["modules"]
    assert summary["conservation"]["energy"] < 2e-2, summary["conservation"]  # measured 1.25e-3
    history = summary["error_history"]
    assert len(history) == 3
    ekin = [h["kinetic_energy"] for h in history]
    epot = [h["potential_energy"] for h in history]
    assert ekin[0] == 0.0 and ekin[0] < ekin[1] < ekin[2]  # falling in
    assert epot[0] > epot[1] > epot[2]
    # the monitor's energies are the engine's diagnostics
    assert history[-1]["total_energy"] == pytest.approx(summary["diagnostics"][-1]["total_energy"], rel=1e-10)
    assert history[-1]["energy_rel_error"] == pytest.approx(summary["conservation"]["energy"], rel=1e-6, abs=1e-12)


# ----------------------------------------------------------------------- Toro
def test_toro_builds_the_sod_tube():
    """Test 1 is Sod: the same particles as the sod scene with the same states; tests 4, 5 are shrunk."""
    toro = ts.load_scene("toro")
    sod = ts.load_scene("sod")
    a = toro.setup(toro.resolve({"test": 1, "n": 100}))
    b = sod.setup(sod.resolve({"n": 100, "t_end": 0.25}))
    for k in ("x", "v", "m", "u"):
        np.testing.assert_array_equal(a.particles[k], b.particles[k])
    assert a.t_end == 0.25 and a.notes["shrink_factor"] == 1.0
    for test in (4, 5):
        s = toro.setup(toro.resolve({"test": test, "n": 100})).notes["shrink_factor"]
        assert 0.3 < s < 1.0, (test, s)


@pytest.fixture(scope="module")
def toro_strong_shock():
    return run("toro", test=3, n=100, n_snapshots=1)


def test_toro_strong_shock(toro_strong_shock):
    summary, p, _ = toro_strong_shock
    s = summary["setup"]["shrink_factor"]
    assert_completed(summary, 0.012 * s)
    assert all_finite(p)
    assert summary["conservation"]["energy"] < 5e-5, summary["conservation"]  # measured 9.6e-6
    err = summary["error"]
    assert err["toro_time"] == pytest.approx(0.012)
    assert 0.0 < err["L1_density"] < 0.25, err  # measured 0.129
    assert err["L1_velocity"] < 0.8, err  # measured 0.44 (star velocity 19.6)
    assert err["L1_pressure"] < 45.0, err  # measured 23.6 (star pressure 461)


def test_toro_123_near_vacuum_completes():
    """The "123" problem (Toro test 2) runs to the end without NaN (no RunFailure at n=100)."""
    summary, p, _ = run("toro", test=2, n=100, n_snapshots=1)
    assert_completed(summary, 0.15)
    assert all_finite(p)
    assert summary["conservation"]["energy"] < 5e-6, summary["conservation"]  # measured 9.6e-7
    err = summary["error"]
    assert 0.0 < err["L1_density"] < 0.05, err  # measured 0.022
    assert err["L1_velocity"] < 0.05 and err["L1_pressure"] < 0.03, err  # measured 0.019, 0.011
    # the centre empties towards the exact rho* = 0.0219 (measured minimum 0.105)
    assert p["rho"].min() < 0.2


# ----------------------------------------------------------------------- f32
F32_RUNS = {  # fixture -> (scene, parameters, error keys, f32 energy bound)
    "noh_2d": ("noh", {"dim": 2, "n": 40, "t_end": 0.6, "n_snapshots": 2},
               ("post_shock_density_rel_error", "shock_radius_rel_error", "L1_density", "L1_velocity"),
               3.5e-4),  # measured 1.17e-4, as f64
    "gresho": ("gresho", {"n": 24, "t_end": 0.2, "n_snapshots": 2}, ("L1_v_phi", "L1_density", "peak_v_phi"),
               3e-6),  # measured 1.02e-6 (f64 1.05e-6)
    "evrard": ("evrard", {"n": 12, "t_end": 0.3, "n_snapshots": 2}, ("initial_potential_energy",),
               4e-3),  # measured 1.25e-3, as f64
    "toro_strong_shock": ("toro", {"test": 3, "n": 100, "n_snapshots": 1}, ("L1_density", "L1_velocity", "L1_pressure"),
                          3e-5),  # measured 9.3e-6 (f64 9.6e-6)
}

_F32_SCRIPT = """
import json, sys
import taichi_sph as ts
out = {}
for name, (scene, kw) in json.loads(sys.argv[1]).items():
    s = ts.Simulation.from_scene(scene, progress=False, precision="f32", **kw).run()
    out[name] = {k: s.get(k) for k in ("status", "precision", "error", "conservation")}
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def f32_runs():
    runs = {name: (scene, kw) for name, (scene, kw, *_rest) in F32_RUNS.items()}
    proc = subprocess.run([sys.executable, "-c", _F32_SCRIPT, json.dumps(runs)], capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("name", list(F32_RUNS))
def test_f32_gives_the_f64_errors(f32_runs, name, request):
    """Measured: every error within 3.3e-5 of the f64 run's (relative)."""
    _scene, _kw, keys, energy_bound = F32_RUNS[name]
    s32, (s64, _, _) = f32_runs[name], request.getfixturevalue(name)
    assert s32["status"] == "completed" and s32["precision"] == "f32"
    for key in keys:
        assert s32["error"][key] == pytest.approx(s64["error"][key], rel=3e-4), key
    assert s32["conservation"]["energy"] < energy_bound, s32["conservation"]
