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
    assert err["shock_radius_rel_error"] < 0.03, err
    assert err["peak_density_ratio"] >= 2.5, err
    assert summary["conservation"]["energy"] < 0.005
    assert summary["conservation"]["momentum"] < 1e-12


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
    assert abs(s32["error"]["L1_density"] - s64["error"]["L1_density"]) < 1e-3
    assert s32["conservation"]["energy"] < 1e-3


def test_f32_planetary_units_stay_finite(tmp_path):
    summary = _run_f32("benz1986", tmp_path, "n=400", "t_end=1.5h", "n_snapshots=1")
    assert summary["status"] == "completed"
    assert summary["conservation"]["energy"] < 0.02
    assert summary["impact"]["planet_mass_earth"] > 0.5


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
    assert summary["conservation"]["energy"] < 5e-3
