"""``taichi-sph sweep``: grids, validation, a Dask sweep of Sod, a killed and resumed sweep, a failing point.

Each run is a real ``taichi-sph run`` subprocess (about 10 s of Taichi start-up and
kernel loading even for 56 particles), so the sweeps are kept to 4 + 3 (+2) runs.
The kill test uses a scene wrapping ``sod`` whose ``mode=hold`` point blocks in a
monitor after its first snapshot (mid-run) while a gate file exists, and whose
``mode=fail`` point raises in setup: the sweep process group is SIGKILLed once the
``ok`` point is finished and the ``hold`` point is midway, then the same command
is run again.
"""
import csv
import math
import os
import signal
import subprocess
import sys
import time

import pytest

from taichi_sph import sweep
from taichi_sph.params import ParameterError

SWEEP = [sys.executable, "-m", "taichi_sph.sweep"]


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def sweep_cli(*args, timeout=60):
    env = dict(os.environ)
    env.pop("TAICHI_SPH_SCENES", None)
    t0 = time.perf_counter()
    proc = subprocess.run([*SWEEP, *args], capture_output=True, text=True, timeout=timeout, env=env)
    return proc, time.perf_counter() - t0


# ------------------------------------------------------------------- the grid
def test_grid_lists_linspace_and_units():
    grid = sweep.parse_grid(["n=50,100", "b=0.08:0.24:9", "v_imp=7km/s:11km/s:5", "kernel=cubic_spline"])
    assert grid["n"] == ["50", "100"]
    assert grid["b"] == ["0.08", "0.1", "0.12", "0.14", "0.16", "0.18", "0.2", "0.22", "0.24"]
    assert grid["v_imp"] == ["7km/s", "8km/s", "9km/s", "10km/s", "11km/s"]
    points = sweep.expand_grid({"a": ["1", "2"], "b": ["x", "y", "z"]})
    assert len(points) == 6 and points[0] == {"a": "1", "b": "x"} and points[-1] == {"a": "2", "b": "z"}
    names = sweep.point_names([{"v_imp": "9km/s", "n": "50"}, {"v_imp": "9 km/s", "n": "50"}])
    assert names[0].startswith("v_imp=9km_s_n=50") and len(set(names)) == 2
    assert all("/" not in n and " " not in n for n in names)


@pytest.mark.parametrize("items", [["n"], ["n="], ["n=1,,2"], ["n=1:2:0"], ["v=1km:2m:3"], ["n=1", "n=2"]])
def test_bad_grid_syntax(items):
    with pytest.raises(ParameterError):
        sweep.parse_grid(items)


def test_plan_resolves_every_point():
    plan = sweep.plan_sweep("sod", {"n": [50, 60], "t_end": "0.01:0.02:2"}, sets={"alpha": "0.5"}, out="x")
    assert len(plan.points) == 4 and plan.resolved[0]["alpha"] == 0.5
    assert [r["t_end"] for r in plan.resolved] == [0.01, 0.02, 0.01, 0.02]
    assert plan.rundir(3).name == "n=60_t_end=0.02"


BAD_SWEEPS = {
    "unknown-parameter": (["sod", "--grid", "nosuch=1,2"], ["nosuch", "allowed", "gamma"]),
    "out-of-range": (["sod", "--grid", "n=50,5"], ["n=", "5", "10", "100000"]),
    "bad-set": (["sod", "--grid", "n=50", "--set", "t_end=banana"], ["t_end", "banana"]),
    "grid-and-set": (["sod", "--grid", "n=50", "--set", "n=60"], ["n", "--grid", "--set"]),
    "unknown-scene": (["nosuchscene", "--grid", "n=1"], ["nosuchscene", "sod"]),
    "no-grid": (["sod"], ["--grid"]),
    "no-threads": (["sod", "--grid", "n=50", "--threads-per-run", "0"], ["--threads-per-run=0", "at least 1"]),
}


@pytest.mark.parametrize("case", list(BAD_SWEEPS))
def test_bad_input_exits_2_with_one_line_before_running(case, tmp_path):
    args, words = BAD_SWEEPS[case]
    proc, _ = sweep_cli(*args, "--out", str(tmp_path / "sw"))
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    for w in words:
        assert w in lines[0], lines[0]
    assert "Starting on arch" not in proc.stdout + proc.stderr
    assert not (tmp_path / "sw").exists()


def test_resume_decision(tmp_path, monkeypatch):
    run = tmp_path / "r"
    run.mkdir()
    assert sweep.how_to_start(run) == ("ran", False, "")
    (run / "checkpoints").mkdir()
    (run / "checkpoints" / "checkpoint_0001.h5").write_text("x")
    monkeypatch.setattr(sweep, "run_supports_resume", lambda *a: True)
    assert sweep.how_to_start(run)[:2] == ("resumed", True)
    task = {"scene": "sod", "rundir": str(run), "sets": {"n": "50"}}
    assert sweep.run_command(task, True)[-1] == "--resume"
    assert sweep.run_command(task, False)[:4] == [sys.executable, "-m", "taichi_sph.cli", "run"]
    monkeypatch.setattr(sweep, "run_supports_resume", lambda *a: False)
    action, resume, note = sweep.how_to_start(run)
    assert (action, resume) == ("restarted", False) and "--resume" in note


def test_local_layout_cpu(monkeypatch):
    monkeypatch.setattr(sweep, "detect_gpus", lambda: [])
    lay = sweep.local_layout()
    assert lay["n_workers"] == max(1, lay["cores"] // 2) and lay["gpus"] == []
    assert lay["threads"] == max(1, lay["cores"] // lay["n_workers"])
    monkeypatch.setattr(sweep, "detect_gpus", lambda: ["0", "1"])
    lay = sweep.local_layout()
    assert lay["n_workers"] == 2 and lay["gpus"] == ["0", "1"] and lay["arch"] == "cuda"
    assert sweep.local_layout(arch="cpu")["gpus"] == []


def test_cluster_doc_mentions_slurm_and_manual_cluster():
    doc = sweep.cluster_doc()
    for word in ("SLURMCluster", "scale(jobs=", "dask scheduler", "dask worker tcp://", "--scheduler"):
        assert word in doc
    assert doc in sweep.__doc__


# ------------------------------------------------------------- real sweeps
def test_sod_sweep_on_a_local_dask_cluster(tmp_path):
    import distributed

    t0 = time.perf_counter()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster:
        result = sweep.run_sweep("sod", {"n": [50, 60], "alpha": "0.5,1"}, sets={"t_end": "0.02"},
                                 out=tmp_path / "sw", scheduler=cluster.scheduler_address, threads_per_run=1,
                                 progress=False)
    assert result.ok, result.rows
    rows = read_csv(tmp_path / "sw" / "sweep.csv")
    assert len(rows) == 4
    assert [(r["n"], r["alpha"]) for r in rows] == [("50", "0.5"), ("50", "1.0"), ("60", "0.5"), ("60", "1.0")]
    for r in rows:
        assert r["status"] == "completed" and r["action"] == "ran", r
        assert math.isfinite(float(r["L1_density"])) and 0 < float(r["L1_density"]) < 0.2
        assert int(r["steps"]) > 0 and float(r["wall_time_s"]) > 0
        assert abs(float(r["conservation_mass"])) < 1e-12
        assert (tmp_path / "sw" / "runs" / r["run"] / "summary.json").exists()
        assert (tmp_path / "sw" / "runs" / r["run"] / "snapshot_0000.hdf5").exists()
    # nothing left to do: the same sweep again starts no cluster and redoes nothing
    again = sweep.run_sweep("sod", {"n": [50, 60], "alpha": "0.5,1"}, sets={"t_end": "0.02"},
                            out=tmp_path / "sw", scheduler="tcp://127.0.0.1:1", progress=False)
    assert again.ok and {r["action"] for r in again.rows} == {"skipped"}
    print(f"4-point sod sweep: {time.perf_counter() - t0:.1f} s")


TEST_SCENE = '''\
"""Sod with test switches: mode=fail raises in setup; mode=hold blocks mid-run while the gate file exists."""
import os
import time

import taichi_sph
from taichi_sph.params import Param
from taichi_sph.scene import load_scene

_sod = load_scene("sod").module
DESCRIPTION = "sod with sweep-test switches"
PARAMETERS = [*_sod.PARAMETERS,
              Param("mode", "ok", "ok, hold or fail", choices=("ok", "hold", "fail"), kind=str),
              Param("gate", None, "mode=hold waits while this file exists", kind=str)]


def setup(p):
    if p["mode"] == "fail":
        raise RuntimeError("deliberate failure in setup (mode=fail)")
    s = _sod.setup(p)
    if p["mode"] == "hold":
        def hold(particles, t):
            deadline = time.time() + 120
            while t > 0 and os.path.exists(p["gate"]) and time.time() < deadline:
                time.sleep(0.1)
            return {}
        s.monitors["hold"] = hold
    return s
'''


def test_killed_sweep_resumes_without_redoing_finished_points(tmp_path):
    scene = tmp_path / "sweeptest.py"
    scene.write_text(TEST_SCENE)
    gate = tmp_path / "gate"
    gate.write_text("hold")
    out = tmp_path / "sw"
    args = [str(scene), "--grid", "mode=fail,ok,hold", "--set", "n=50", "--set", "t_end=0.02",
            "--set", f"gate={gate}", "--out", str(out), "--workers", "2", "--threads-per-run", "1", "--quiet"]
    runs = {m: out / "runs" / f"mode={m}" for m in ("ok", "hold", "fail")}
    t0 = time.perf_counter()
    proc = subprocess.Popen([*SWEEP, *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        deadline = time.time() + 240
        while time.time() < deadline:  # ok finished, ok and fail recorded, hold midway (first snapshot, no summary)
            rows = read_csv(out / "sweep.csv") if (out / "sweep.csv").exists() else []
            recorded = {r["run"]: r["status"] for r in rows}
            # the run folder is finished before the client records it in sweep.csv: wait for both (a loaded
            # machine can take more than the second below between the two)
            if (sweep.is_finished(runs["ok"]) and recorded.get("mode=ok") == "completed"
                    and recorded.get("mode=fail") == "failed" and (runs["hold"] / "snapshot_0000.hdf5").exists()):
                break
            assert proc.poll() is None, proc.stdout.read()
            time.sleep(0.2)
        else:
            pytest.fail("the sweep did not reach the kill point in time")
        time.sleep(1.0)  # the hold run sits in its monitor, before snapshot 1
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the client, the Dask workers and the runs
        proc.wait()
        proc.stdout.close()
    assert not (runs["hold"] / "summary.json").exists()
    rows = {r["run"]: r for r in read_csv(out / "sweep.csv")}
    assert rows["mode=ok"]["status"] == "completed" and rows["mode=hold"]["status"] == "missing"
    ok_mtime = (runs["ok"] / "summary.json").stat().st_mtime_ns
    ok_log = (runs["ok"] / "sweep_stdout.log").stat().st_mtime_ns
    t_kill = time.perf_counter() - t0

    gate.unlink()
    proc2, t_resume = sweep_cli(*args, timeout=300)
    assert proc2.returncode == 3, proc2.stdout + proc2.stderr  # 3: a point failed, the others completed
    rows = {r["run"]: r for r in read_csv(out / "sweep.csv")}
    assert len(rows) == 3
    assert rows["mode=ok"]["status"] == "completed" and rows["mode=ok"]["action"] == "skipped"
    assert (runs["ok"] / "summary.json").stat().st_mtime_ns == ok_mtime  # not redone
    assert (runs["ok"] / "sweep_stdout.log").stat().st_mtime_ns == ok_log
    assert rows["mode=hold"]["status"] == "completed", rows["mode=hold"]
    assert rows["mode=hold"]["action"] in ("ran", "resumed", "restarted")
    assert math.isfinite(float(rows["mode=hold"]["L1_density"]))
    assert sweep.is_finished(runs["hold"])
    fail = rows["mode=fail"]
    assert fail["status"] == "failed" and fail["exit_code"] not in ("", "0")
    assert "deliberate failure in setup" in fail["message"], fail
    assert fail["L1_density"] == ""
    assert "1 failed" in proc2.stdout and "mode=fail" in proc2.stdout
    print(f"kill after {t_kill:.1f} s, resume {t_resume:.1f} s")


def test_gpu_layout_gives_each_worker_its_own_device():
    """One worker per GPU, each seeing only its own CUDA_VISIBLE_DEVICES (checked without GPUs)."""
    from distributed import Client

    cluster = sweep.start_local_cluster({"gpus": ["0", "1"], "n_workers": 2})
    try:
        with Client(cluster) as client:
            seen = client.run(lambda: os.environ.get("CUDA_VISIBLE_DEVICES"))
            sat = client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.WORKER_SATURATION)
    finally:
        cluster.close()
    assert sorted(seen.values()) == ["0", "1"]
    assert sat == 1.0
