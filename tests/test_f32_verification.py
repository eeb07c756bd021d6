"""The verification scenes in f32, the GPU precision, at the parameters of tests/test_verification_scenes.py.

One subprocess runs them all (this test session's Taichi runtime is f64; a process holds one runtime).
Each error must be within a few percent of the f64 run's (measured in this session's runtime), and
energy conserved to a bound set from the f32 value measured at these parameters (quoted beside it).
"""
import json
import subprocess
import sys

import pytest

import taichi_sph as ts
from taichi_sph import backend

pytestmark = pytest.mark.skipif(backend.current().precision != "f64", reason="compares f32 against f64")

RUNS = {  # scene -> (parameters, error keys compared, relative tolerance against f64, f32 energy bound)
    "noh": ({"dim": 2, "n": 40, "t_end": 0.6, "n_snapshots": 2},
            ("post_shock_density_rel_error", "shock_radius_rel_error", "L1_density", "L1_velocity"), 0.03, 1e-3),
    "gresho": ({"n": 24, "t_end": 0.2, "n_snapshots": 2}, ("L1_v_phi", "L1_density", "peak_v_phi"), 0.03, 1e-4),
    "evrard": ({"n": 12, "t_end": 0.3, "n_snapshots": 2}, ("initial_potential_energy",), 1e-4, 5e-3),
    "toro": ({"test": 3, "n": 100, "n_snapshots": 1}, ("L1_density", "L1_velocity", "L1_pressure"), 0.03, 1e-4),
    "sedov": ({"n": 14, "t_end": 0.05}, ("shock_radius_rel_error", "peak_density_ratio", "L1_density"), 0.03, 2e-3),
}

_SCRIPT = """
import json, sys
import taichi_sph as ts
runs = json.loads(sys.argv[1])
out = {}
for scene, kw in runs.items():
    s = ts.Simulation.from_scene(scene, progress=False, precision="f32", **kw).run()
    out[scene] = {k: s.get(k) for k in ("status", "precision", "error", "conservation")}
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def f32_runs():
    runs = {scene: kw for scene, (kw, *_rest) in RUNS.items()}
    proc = subprocess.run([sys.executable, "-c", _SCRIPT, json.dumps(runs)], capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("scene", list(RUNS))
def test_f32_matches_f64(f32_runs, scene):
    kw, keys, rel, energy_bound = RUNS[scene]
    s32 = f32_runs[scene]
    assert s32["status"] == "completed" and s32["precision"] == "f32"
    s64 = ts.Simulation.from_scene(scene, progress=False, **kw).run()
    for key in keys:
        assert s32["error"][key] == pytest.approx(s64["error"][key], rel=rel), key
    assert s32["conservation"]["energy"] < energy_bound, s32["conservation"]
