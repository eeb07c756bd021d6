"""What the scenes promise at their default resolution, and that f32 (the GPU precision) works.

f32 runs go through a subprocess: this test session's Taichi runtime is f64.
"""
import json
import subprocess
import sys

import taichi_sph as ts


def test_sedov_default_resolution_meets_the_sedov_taylor_solution():
    summary = ts.Simulation.from_scene("sedov", progress=False).run()
    err = summary["error"]
    # measured 2026-12-20: shock radius 2.7% off, peak 2.63, energy 6.0e-4, momentum 4e-15
    assert err["shock_radius_rel_error"] < 0.03, err
    assert err["peak_density_ratio"] >= 2.5, err
    assert summary["conservation"]["energy"] < 2e-3
    assert summary["conservation"]["momentum"] < 1e-13


def _run_f32(scene, tmp_path, *sets):
    out = tmp_path / scene
    cmd = [sys.executable, "-m", "taichi_sph.cli", "run", scene, "--precision", "f32", "--out", str(out), "--quiet",
           "--no-render"]
    for s in sets:
        cmd += ["--set", s]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads((out / "summary.json").read_text())


def test_f32_sod_matches_f64(tmp_path):
    s32 = _run_f32("sod", tmp_path, "n=200")
    assert s32["precision"] == "f32"
    s64 = ts.Simulation.from_scene("sod", n=200, progress=False).run()
    # measured 2026-12-20: L1 differs by 9e-8 (f32 round-off), f32 energy 8.3e-6 (f64: 8.2e-6); bounds
    # ~10x and ~4x, for another CPU's rounding
    assert abs(s32["error"]["L1_density"] - s64["error"]["L1_density"]) < 1e-6
    assert s32["conservation"]["energy"] < 3e-5


def test_f32_planetary_units_stay_finite(tmp_path):
    summary = _run_f32("benz1986", tmp_path, "n=400", "t_end=1.5h", "n_snapshots=1")
    assert summary["status"] == "completed"
    # measured 2026-12-20: energy 2.4e-3 (f64 runs of this impact: 2.2e-3); planet 1.097 of 1.14 M_E
    assert summary["conservation"]["energy"] < 5e-3
    assert 1.05 < summary["impact"]["planet_mass_earth"] < 1.14


def test_canonical_scene_sets_up_the_canup_impact():
    sim = ts.Simulation.from_scene("canonical", n=200, t_end=0.05, n_snapshots=1, progress=False)
    geo = sim.setup.notes["geometry"]
    assert abs(geo["b"] - 0.7071) < 1e-3
    assert abs(geo["v_contact"] / geo["v_esc"] - 1) < 1e-9
    m = sim.particles()["m"]
    assert abs(m.sum() - 1.02) < 1e-6


def test_f32_individual_time_steps(tmp_path):
    """Time bins in f32 (the GPU precision): a Sedov blast whose bins spread, energy still conserved."""
    summary = _run_f32("sedov", tmp_path, "n=12", "t_end=0.02", "timestep=individual")
    assert summary["status"] == "completed" and summary["precision"] == "f32"
    counters = summary["counters"]
    assert len(counters["updates_per_bin"]) >= 3
    assert counters["particle_updates"] < counters["all_active_updates"]
    assert summary["conservation"]["energy"] < 1.5e-3  # measured 3.7e-4 (2026-12-20)
