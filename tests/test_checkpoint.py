"""Checkpoints and restarts that lose nothing (CPU backend: bit-identical).

One uninterrupted Sedov run (n=12, ~50 steps, a checkpoint every 5 steps) is
the reference. Against it: (a) a clean in-process stop and resume; (b) a CLI
run killed with SIGKILL twice at seeded random moments after a checkpoint
exists, resumed each time; (c) SIGINT: checkpoint, exit 130, resume; (d) a
truncated newest checkpoint is skipped for the older one; (e) a NaN makes the
run fail with failure.json, exit 3 and the last good snapshot kept. Every
comparison is exact: every PartType0 dataset of every snapshot (and, in
process, every allocated particle field).
"""
import json
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import taichi_sph as ts
from taichi_sph import backend, cli
from taichi_sph.integrators import make_integrator
from taichi_sph.run import simulation
from taichi_sph.io.checkpoint import (
    CheckpointError,
    latest_checkpoint,
    list_checkpoints,
    read_checkpoint,
    write_checkpoint,
)
from taichi_sph.io.snapshot import list_snapshots
from taichi_sph.run.signals import StopSignals
from taichi_sph.run.simulation import ResumeError, RunInterrupted

PARAMS = {"n": "12", "t_end": "0.05"}  # strings, parsed as the CLI parses them
EVERY = 5
SETS = [a for k, v in PARAMS.items() for a in ("--set", f"{k}={v}")]
_SCRIPT = Path(sys.executable).with_name("taichi-sph")
CLI = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "taichi_sph.cli"]
WAIT_S = 120.0


def new_sim():
    return ts.Simulation.from_scene("sedov", progress=False, **PARAMS)


def snapshot_data(out):
    """{snapshot name: {dataset: array}} of every PartType0 dataset of every snapshot."""
    data = {}
    for path in list_snapshots(out):
        with h5py.File(path, "r") as f:
            data[path.name] = {k: d[()] for k, d in f["PartType0"].items()}
    return data


def assert_same_snapshots(out, ref):
    got = snapshot_data(out)
    assert list(got) == list(ref["snapshots"])
    for name, datasets in ref["snapshots"].items():
        assert set(got[name]) == set(datasets), name
        for key, a in datasets.items():
            b = got[name][key]
            assert a.dtype == b.dtype and a.shape == b.shape, (name, key)
            assert np.array_equal(a, b), f"{name}/{key} differs from the uninterrupted run"


def assert_same_summary(out, ref):
    s = json.loads((Path(out) / "summary.json").read_text())
    assert s["status"] == "completed"
    for key in ("steps", "t", "diagnostics", "error_history", "snapshots", "counters"):
        assert s[key] == ref["summary"][key], key
    return s


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    if backend.current().arch != "cpu":
        pytest.skip("bit-identical restarts are promised on the CPU backend")
    out = tmp_path_factory.mktemp("ckpt") / "reference"
    sim = new_sim()
    summary = sim.run(out=out, checkpoint_every=EVERY)
    assert summary["steps"] > 40, "the run must be long enough for kills to land mid-run"
    return {"sim": sim, "out": out, "particles": sim.particles(), "snapshots": snapshot_data(out),
            "summary": json.loads((out / "summary.json").read_text()), "steps": summary["steps"]}


def scramble(sim):
    """Overwrite every particle field and the loop's state with garbage: a resume must restore them all
    (reusing a Simulation whose kernels are compiled keeps the test fast; (b) resumes fresh processes)."""
    for field in sim.system.p.fields.values():
        a = field.to_numpy()
        field.from_numpy(np.full_like(a, -7 if a.dtype.kind in "iu" else np.nan))
    sim.t, sim.steps, sim.next_output = -1.0, -1, -1
    sim.history, sim.monitor_history, sim.snapshots = [], {}, []
    sim.integrator.dt_next, sim.integrator.accepted = None, -1
    sim.system.rate_evaluations = -1


def assert_same_particles(sim, ref):
    got = sim.particles()
    assert set(got) == set(ref["particles"])
    for name, a in ref["particles"].items():
        assert a.dtype == got[name].dtype and np.array_equal(a, got[name]), name


def run_cli(*args, **kw):
    return subprocess.Popen([*CLI, "run", "sedov", *SETS, "--quiet", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def wait_for(cond, proc, what):
    deadline = time.monotonic() + WAIT_S
    while not cond():
        if proc.poll() is not None:
            pytest.fail(f"the run ended (rc={proc.returncode}) before {what}:\n{proc.stderr.read()}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.02)


def newest_step(out):
    ckpts = list_checkpoints(out)
    return int(ckpts[-1].stem.split("_")[1]) if ckpts else -1


# --------------------------------------------------------------------------- (a)
def test_clean_stop_and_resume_is_bit_identical(reference, tmp_path):
    out = tmp_path / "run"
    sim = new_sim()
    orig = sim.integrator.step

    def step(dt_max):
        dt = orig(dt_max)
        if sim.integrator.accepted == 13:
            sim.request_stop()  # what SIGINT does
        return dt

    sim.integrator.step = step
    with pytest.raises(RunInterrupted) as info:
        sim.run(out=out, checkpoint_every=EVERY)
    assert info.value.checkpoint.name == "checkpoint_000013.h5"
    assert [p.name for p in list_checkpoints(out)] == ["checkpoint_000010.h5", "checkpoint_000013.h5"]  # last two
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"

    ckpt = read_checkpoint(out / "checkpoints" / "checkpoint_000013.h5")
    assert set(ckpt.particles) == set(sim.system.p.fields)  # every allocated field, exact dtype
    for name, field in sim.system.p.fields.items():
        assert np.array_equal(ckpt.particles[name], field.to_numpy()), name
    assert ckpt.meta["step"] == 13 and ckpt.meta["integrator_state"]["dt_next"] == sim.integrator.dt_next

    resumed = sim  # a fresh object (and process) resumes in (b)
    resumed.integrator.step = orig
    scramble(resumed)
    summary = resumed.run(out=out, checkpoint_every=EVERY, resume=True)
    assert summary["restarts"] == 1
    assert_same_particles(resumed, reference)
    assert_same_snapshots(out, reference)
    assert_same_summary(out, reference)
    log = (out / "log.txt").read_text()
    assert "resume from checkpoints/checkpoint_000013.h5" in log and "completed" in log


# --------------------------------------------------------------------------- (b)
def kill_mid_run(proc, out, after, rng):
    """SIGKILL ``proc`` at a random moment after its checkpoint of step ``after + EVERY`` (up to 1.5
    checkpoint intervals later, as measured between ``after`` and ``after + EVERY``): it may land in a
    step, a snapshot write or a checkpoint write. Returns the newest checkpoint's step."""
    wait_for(lambda: newest_step(out) >= after, proc, f"checkpoint {after}")
    t0 = time.monotonic()
    wait_for(lambda: newest_step(out) >= after + EVERY, proc, f"checkpoint {after + EVERY}")
    time.sleep(rng.uniform(0.0, 1.5) * (time.monotonic() - t0))
    assert proc.poll() is None, "the kill must land mid-run"
    proc.send_signal(signal.SIGKILL)
    assert proc.wait(30) == -signal.SIGKILL
    proc.communicate()
    return newest_step(out)


def test_sigkill_twice_then_resume_is_bit_identical(reference, tmp_path):
    rng = random.Random(1986)
    out = tmp_path / "killed"
    common = ["--out", str(out), "--checkpoint-every", str(EVERY)]
    killed_at = kill_mid_run(run_cli(*common), out, EVERY, rng)
    kill_mid_run(run_cli(*common, "--resume"), out, killed_at + EVERY, rng)

    proc = run_cli(*common, "--resume")
    stdout, stderr = proc.communicate(timeout=WAIT_S)
    assert proc.returncode == 0, stderr
    assert_same_snapshots(out, reference)
    s = assert_same_summary(out, reference)
    assert s["restarts"] == 2
    run = json.loads((out / "run.json").read_text())
    assert len(run["sessions"]) == 3 and run["sessions"][0]["resumed_from"] is None
    assert all(s["resumed_from"] for s in run["sessions"][1:])
    assert not list(out.glob("**/*.tmp"))


# --------------------------------------------------------------------------- (c)
def test_sigint_checkpoints_exits_130_and_resumes(reference, tmp_path, capsys):
    out = tmp_path / "sigint"
    common = ["--out", str(out), "--checkpoint-every", str(EVERY)]
    proc = run_cli(*common)
    wait_for(lambda: newest_step(out) >= EVERY, proc, "the first checkpoint")
    time.sleep(random.Random(7).uniform(0.0, 0.05))
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=WAIT_S)
    assert proc.returncode == cli.EXIT_INTERRUPTED, stderr
    assert "--resume" in stderr and str(out) in stderr
    stopped = newest_step(out)
    assert 0 < stopped < reference["steps"]
    ckpt, skipped = latest_checkpoint(out)
    assert ckpt is not None and not skipped and ckpt.step == stopped
    assert "interrupted" in (out / "log.txt").read_text()

    # resuming with other parameters is refused (exit 2) before anything runs
    rc = cli.main(["run", "sedov", "--set", "n=12", "--set", "t_end=0.06", *common, "--resume"])
    assert rc == cli.EXIT_BAD_INPUT and "t_end" in capsys.readouterr().err
    assert newest_step(out) == stopped

    sim = reference["sim"]  # the fresh-process resume is (b)'s
    scramble(sim)
    sim.run(out=out, checkpoint_every=EVERY, resume=True)
    assert_same_particles(sim, reference)
    assert_same_snapshots(out, reference)
    assert_same_summary(out, reference)


# --------------------------------------------------------------------------- (d)
def test_corrupt_newest_checkpoint_is_skipped(reference, tmp_path):
    out = tmp_path / "corrupt"
    shutil.copytree(reference["out"], out)
    older, newest = list_checkpoints(out)
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])  # truncated
    ckpt, skipped = latest_checkpoint(out)
    assert ckpt.path == older and [p for p, _ in skipped] == [newest]
    with pytest.raises(CheckpointError):
        read_checkpoint(newest)

    sim = reference["sim"]
    scramble(sim)
    sim.run(out=out, checkpoint_every=EVERY, resume=True)
    assert_same_particles(sim, reference)
    assert_same_snapshots(out, reference)
    assert_same_summary(out, reference)
    assert "skipping invalid checkpoint" in (out / "log.txt").read_text()
    read_checkpoint(newest)  # rewritten, valid

    # a flipped byte fails the checksum; a file without the completeness marker is incomplete
    raw = bytearray(older.read_bytes())
    flipped = tmp_path / "checkpoint_000001.h5"
    with h5py.File(older, "r") as f:
        offset = f["particles/x"].id.get_offset()
    raw[offset + 11] ^= 0x40
    flipped.write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match="checksum"):
        read_checkpoint(flipped)
    p = write_checkpoint(tmp_path / "c" / "checkpoint_000002.h5", {"x": np.arange(4.0)},
                         {"step": 2, "integrator_state": {"dt_next": 0.1, "k": np.arange(3, dtype=np.float32)}})
    c = read_checkpoint(p)
    assert c.meta["integrator_state"]["k"].dtype == np.float32 and c.meta["integrator_state"]["dt_next"] == 0.1
    with h5py.File(p, "r+") as f:
        f.attrs["complete"] = 0
    with pytest.raises(CheckpointError, match="incomplete"):
        read_checkpoint(p)


def test_resume_refuses_another_runs_checkpoint(reference, tmp_path):
    out = tmp_path / "other"
    shutil.copytree(reference["out"], out)
    sim = ts.Simulation.from_scene("sedov", progress=False, n="12", t_end="0.05", alpha="0.5")
    with pytest.raises(ResumeError, match="alpha"):
        sim.run(out=out, resume=True)


# --------------------------------------------------------------------------- (e)
def test_failure_writes_failure_json_and_keeps_last_snapshot(reference, tmp_path, monkeypatch, capsys):
    out = tmp_path / "failed"
    real_make = simulation.make_integrator
    bad_step = reference["summary"]["diagnostics"][1]["step"] + 2  # just after snapshot 1

    def make(name, system):
        integrator = real_make(name, system)
        orig = integrator.step

        def step(dt_max):
            dt = orig(dt_max)
            if integrator.accepted == bad_step:
                system.p.u[7] = float("nan")
            return dt

        integrator.step = step
        return integrator

    monkeypatch.setattr(simulation, "make_integrator", make)
    rc = cli.main(["run", "sedov", *SETS, "--out", str(out), "--quiet", "--checkpoint-every", str(EVERY)])
    assert rc == cli.EXIT_RUN_FAILED
    assert "failure.json" in capsys.readouterr().err
    failure = json.loads((out / "failure.json").read_text())
    assert failure["particle"] == 7 and failure["step"] == bad_step
    assert failure["state"]["u"] == "nan" and "non-finite" in failure["message"]
    assert set(failure["state"]) >= {"x", "v", "a", "h", "rho", "u", "dudt"}
    # the snapshots written before the failure are kept, identical to the good run's
    kept = snapshot_data(out)
    assert list(kept) == list(reference["snapshots"])[:2] and failure["last_snapshot"] == "snapshot_0001.hdf5"
    for name, datasets in kept.items():
        for key, a in datasets.items():
            assert np.array_equal(a, reference["snapshots"][name][key]), (name, key)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["steps"] == bad_step
    assert f"FAILED at step {bad_step}" in (out / "log.txt").read_text()


def test_timestep_collapse_names_the_limiting_particle(reference, tmp_path):
    sim = reference["sim"]  # any state will do: a floor above every step fails at the first one
    physics = sim.system.physics
    floor, physics.dt_min = physics.dt_min, 1.0
    try:
        with pytest.raises(simulation.RunFailure, match="dt_min"):
            sim.run(out=tmp_path / "collapse", t_end=1.0)  # past the state's time (0.05)
    finally:
        physics.dt_min = floor
    failure = json.loads((tmp_path / "collapse" / "failure.json").read_text())
    assert failure["particle"] == failure["info"]["particle"] and failure["info"]["criterion"] in ("courant",
                                                                                                   "acceleration")
    assert failure["state"]["dt_i"] == failure["info"]["dt"] and failure["last_snapshot"] == "snapshot_0000.hdf5"


# --------------------------------------------------------------------------- every integrator
def test_every_integrator_that_starts_its_own_way_resumes_its_own_way():
    """An integrator whose start() evaluates or derives more than the base class's needs a resume() that
    derives the same from the restored fields (the base resume() does nothing)."""
    from taichi_sph.integrators import NAMES, integrator_class
    from taichi_sph.integrators.base import Integrator
    from taichi_sph.integrators.leapfrog_bins import LeapfrogBins

    classes = [integrator_class(name) for name in NAMES] + [LeapfrogBins]
    own_start = [c for c in classes if c.start is not Integrator.start]
    assert {c.__name__ for c in own_start} >= {"RKF12", "RKF45", "Auto", "LeapfrogBins"}
    for c in own_start:
        if c is not LeapfrogBins:  # its start() only sets the active flags, which a checkpoint holds
            assert c.resume is not Integrator.resume, c.__name__


@pytest.mark.parametrize("integrator,timestep,scene", [("rkf12", "global", "sedov"), ("rkf45", "global", "sedov"),
                                                      ("pc", "global", "sedov"), ("auto", "global", "sedov"),
                                                      ("leapfrog", "individual", "sedov"),
                                                      ("leapfrog", "individual", "evrard"),
                                                      ("leapfrog", "individual", "evrard-boundary")])
def test_every_integrator_resumes_bit_identically(integrator, timestep, scene, tmp_path):
    """A hydro run (sedov, 12^3) stopped at step 6 and resumed from its checkpoint ends bit-identical
    to an uninterrupted run, for the adaptive and predictor-corrector integrators too (their error
    scales are deterministic sums: taichi_sph.reduce) and for individual time steps (the bins, ticks
    and kick state are particle fields; the block is the integrator's state). The resume gets a new
    integrator object, so nothing but the checkpoint carries its state: with global steps on the same
    System, every particle field scrambled (its compiled kernels kept: fast); with the bins, which add
    particle fields, in a new Simulation; with gravity (evrard) the interruption falls inside a block,
    where each particle's far gravity is frozen state; with "evrard-boundary" it falls at a block's end
    that started the next block in the same step (from that step's neighbour lists, which a resume lacks).
    Fresh processes resume in (b)."""
    if backend.current().arch != "cpu":
        pytest.skip("bit-identical restarts are promised on the CPU backend")
    scene, _, where = scene.partition("-")
    span = {"sedov": "0.02", "evrard": "0.3"}[scene]
    params = {**PARAMS, "t_end": span, "integrator": integrator, "timestep": timestep}
    if where == "boundary":  # one output: blocks end before it, limited by the particles' steps
        params["n_snapshots"] = "1"
    if integrator != "leapfrog":
        params["rtol"] = "1e-4"
    ref_out = tmp_path / "ref"
    sim = ts.Simulation.from_scene(scene, progress=False, **params)
    initial = sim.particles()
    sim.run(out=ref_out, checkpoint_every=3)
    ref = {"particles": sim.particles(), "snapshots": snapshot_data(ref_out),
           "summary": json.loads((ref_out / "summary.json").read_text())}
    assert ref["summary"]["steps"] > 6
    out = tmp_path / "run"
    sim.reset(initial)  # the interrupted run: the same start (tests/test_api.py), kernels kept
    orig = sim.integrator.step

    stopped_at_tick = []

    def step(dt_max):
        dt = orig(dt_max)
        mid_block = timestep == "global" or sim.integrator.tick != 0
        if where == "boundary":  # a block ended and the next one started in this step
            mid_block = sim.integrator.tick == 0 and sim.integrator.started
        if sim.integrator.accepted >= 6 and mid_block and not stopped_at_tick:  # bins: inside a block
            stopped_at_tick.append(getattr(sim.integrator, "tick", None))
            sim.request_stop()
        return dt

    sim.integrator.step = step
    with pytest.raises(RunInterrupted):
        sim.run(out=out, checkpoint_every=3)
    assert stopped_at_tick
    if timestep == "global":
        resumed = sim
        scramble(resumed)
        resumed.integrator = make_integrator(integrator, resumed.system)
    else:
        resumed = ts.Simulation.from_scene(scene, progress=False, **params)
    resumed.run(out=out, checkpoint_every=3, resume=True)
    assert_same_particles(resumed, ref)
    assert_same_snapshots(out, ref)
    s = json.loads((out / "summary.json").read_text())
    for key in ("steps", "t", "diagnostics", "snapshots", "counters"):
        assert s[key] == ref["summary"][key], key


def test_stop_signals_abort_on_the_same_signal_twice_only():
    """SIGINT records a stop; SIGTERM then (a sweep worker's death under a run it has just sent SIGINT)
    keeps the stop at the next step boundary; SIGINT again aborts at once."""
    stop = StopSignals()
    stop.install()
    try:
        signal.raise_signal(signal.SIGINT)
        assert stop.received == signal.SIGINT
        try:
            signal.raise_signal(signal.SIGTERM)
        except KeyboardInterrupt:
            pytest.fail("SIGTERM after SIGINT aborted the run instead of keeping its stop at a checkpoint")
        assert stop.received == signal.SIGINT
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
    finally:
        stop.restore()
