"""CUDA checks (``-m cuda``): the same physics on ``--arch cuda`` in f32 and f64.

Each runs in a subprocess (the test session's runtime is the CPU's). Skipped,
with the reason, where no CUDA driver is present: CI and the developers'
machines have no GPU; tools/gpu_check.sh runs these on a lent one.
"""
import ctypes.util
import json
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.cuda,
              pytest.mark.skipif(ctypes.util.find_library("cuda") is None, reason="no CUDA driver (libcuda) here")]

_GRAVITY = r"""
import json, sys, numpy as np
sys.path.insert(0, "tools")
from taichi_sph import backend
backend.init("cuda", sys.argv[1])
from bench_gravity import bench_gravity
print(json.dumps(bench_gravity(n_list=(4096,), repeats=1, previous_max_n=0)[0]))
"""


@pytest.mark.parametrize("precision", ["f32", "f64"])
def test_cuda_gravity_matches_numpy(precision):
    out = subprocess.run([sys.executable, "-c", _GRAVITY, precision], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    row = json.loads(out.stdout.strip().splitlines()[-1])
    assert row["arch"] == "cuda"
    assert row["mixed_rms_rel_err"] < 1e-6 and row["mixed_max_rel_err"] < 1e-4
    assert row["f64_max_rel_err"] < (1e-10 if precision == "f64" else 1e-4)


@pytest.mark.parametrize("precision", ["f32", "f64"])
def test_cuda_sedov_runs_and_conserves(precision, tmp_path):
    out = subprocess.run([sys.executable, "-m", "taichi_sph.cli", "run", "sedov", "--arch", "cuda", "--precision",
                          precision, "--set", "n=16", "--set", "t_end=0.01", "--quiet", "--out", str(tmp_path / "r")],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["arch"] == "cuda" and summary["status"] == "completed"
    assert summary["conservation"]["energy"] < 1e-2
