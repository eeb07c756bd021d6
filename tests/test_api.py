"""The README's Python API example runs as written (outputs in a temporary folder).

    import taichi_sph as ts
    sim = ts.Simulation.from_scene("sod", n=200, t_end=0.1)
    summary = sim.run(out="runs/sod-api")
    print(summary["error"]["L1_density"], summary["conservation"]["energy"])
    rho = sim.particles()["rho"]
"""
import contextlib
import io
import json
import os

import numpy as np
import pytest

import taichi_sph as ts


@pytest.fixture(scope="module")
def api_run(tmp_path_factory):
    """The five README lines verbatim (relative output path, progress bar on), in a temporary cwd."""
    cwd = tmp_path_factory.mktemp("api")
    old = os.getcwd()
    os.chdir(cwd)
    buf = io.StringIO()
    try:
        with contextlib.redirect_stdout(buf):
            sim = ts.Simulation.from_scene("sod", n=200, t_end=0.1)
            summary = sim.run(out="runs/sod-api")
            print(summary["error"]["L1_density"], summary["conservation"]["energy"])
            rho = sim.particles()["rho"]
    finally:
        os.chdir(old)
    return {"sim": sim, "summary": summary, "rho": rho, "out": cwd / "runs" / "sod-api", "printed": buf.getvalue()}


def test_readme_example_as_written(api_run):
    summary, rho = api_run["summary"], api_run["rho"]
    printed = api_run["printed"].split()
    assert float(printed[-2]) == summary["error"]["L1_density"]
    assert float(printed[-1]) == summary["conservation"]["energy"]
    assert isinstance(rho, np.ndarray) and rho.shape == (summary["n_particles"],)
    assert (api_run["out"] / "summary.json").is_file()
    assert (api_run["out"] / "snapshot_0000.hdf5").is_file()


def test_summary_values(api_run):
    sim, summary, out = api_run["sim"], api_run["summary"], api_run["out"]
    assert summary["status"] == "completed"
    assert summary["scene"] == "sod"
    assert summary["parameters"]["n"] == 200 and summary["parameters"]["t_end"] == 0.1
    assert summary["t_end"] == 0.1 and summary["t"] == 0.1
    assert summary["n_particles"] == sim.system.n == 225  # 200 left of x = 0, 25 right (density 1/8)
    assert summary["steps"] > 0
    l1 = summary["error"]["L1_density"]
    assert np.isfinite(l1) and 0 < l1 < 0.02, l1
    cons = summary["conservation"]
    assert cons["mass"] == 0.0 and cons["energy"] < 5e-3 and cons["momentum"] < 1e-12, cons
    # the time-step rules as run, defaults resolved (sod: Monaghan's form, C = 0.3)
    assert summary["time_step"] == {"integrator": "leapfrog", "timestep": "global", "accel_factor": 0.3,
                                    "dt_max": None, "dt_min": 0.0, "courant_form": "monaghan", "courant": 0.3}
    # the file on disk is the returned summary
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["error"]["L1_density"] == l1
    assert on_disk["steps"] == summary["steps"]


def test_particles_are_numpy(api_run):
    sim, summary = api_run["sim"], api_run["summary"]
    p = sim.particles()
    n = summary["n_particles"]
    for name in ("x", "v", "m", "h", "u", "rho", "P"):
        assert isinstance(p[name], np.ndarray), name
        assert p[name].shape[0] == n, name
        assert np.all(np.isfinite(p[name])), name
    assert p["x"].shape == (n, 1)
    assert np.all(p["rho"] > 0)
    # a copy: editing it does not touch the run
    p["rho"][:] = -1
    assert np.all(sim.particles()["rho"] > 0)


def test_from_scene_rejects_bad_parameters():
    with pytest.raises(ts.ParameterError, match="nosuch"):
        ts.Simulation.from_scene("sod", nosuch=1)
    with pytest.raises(ts.ParameterError, match="n="):
        ts.Simulation.from_scene("sod", n=-5)
    with pytest.raises(ts.ParameterError, match="nosuchscene"):
        ts.Simulation.from_scene("nosuchscene")


def test_reset_reruns_from_a_new_state_bit_identically():
    """Simulation.reset(arrays) keeps the compiled run and starts the clock again: a rerun from the
    initial state equals the first run bit for bit, after the store was reordered in between."""
    sim = ts.Simulation.from_scene("sedov", n=8, t_end=0.002, n_snapshots=1, progress=False)
    start = {k: v for k, v in sim.particles().items() if k in ("x", "v", "m", "h", "u")}
    one = sim.run()
    first = sim.particles()
    sim.reset(start)
    assert sim.t == 0.0 and sim.steps == 0
    two = sim.run()
    second = sim.particles()
    for k in ("x", "v", "u", "rho", "h"):
        np.testing.assert_array_equal(first[k], second[k])
    assert one["counters"] == two["counters"] and one["steps"] == two["steps"]
    with pytest.raises(ValueError, match="reset: 3 particles"):
        sim.reset({k: v[:3] for k, v in start.items()})
