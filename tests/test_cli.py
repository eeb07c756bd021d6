"""The ``taichi-sph`` command line, run as a real subprocess, and unit-carrying values.

Bad input (unknown scene or parameter, out-of-range or unreadable value) must
exit 2 with a one-line message naming the culprit and the allowed values,
before the Taichi runtime starts (no "[Taichi] Starting on arch" line, no output
folder, in seconds rather than a compile's minutes). A short Sod run writes summary.json and SWIFT
layout snapshots, the last one at exactly t_end. Scene files run as scripts.
"""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from taichi_sph.units import parse_quantity

REPO = Path(__file__).resolve().parents[1]
_SCRIPT = Path(sys.executable).with_name("taichi-sph")
CLI = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "taichi_sph.cli"]
#: ti.init's banner: present only once the runtime (and so kernel compilation) has started.
RUNTIME_STARTED = "Starting on arch"
#: A bad-input exit takes ~1.5 s (importing Taichi); the bound allows a loaded 2-core machine (5.1 s was
#: seen beside a study and the suite's other worker) and still fails a run that set up a scene first.
FAST_S = 15.0


def taichi_sph(*args, cwd=None, timeout=120):
    """Run the console script; returns (CompletedProcess, seconds)."""
    env = dict(os.environ)
    env.pop("TAICHI_SPH_SCENES", None)
    t0 = time.perf_counter()
    proc = subprocess.run([*CLI, *args], capture_output=True, text=True, cwd=cwd, timeout=timeout, env=env)
    return proc, time.perf_counter() - t0


def error_line(proc) -> str:
    """The one-line error message on stderr (the import banner of Taichi goes to stdout)."""
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one error line on stderr, got:\n{proc.stderr}"
    return lines[0]


# ---------------------------------------------------------------- listing
def test_scenes_lists_sod_and_sedov_with_descriptions():
    proc, _ = taichi_sph("scenes")
    assert proc.returncode == 0, proc.stderr
    rows = {ln.split()[0]: ln.split(None, 1)[1] for ln in proc.stdout.splitlines()
            if ln.strip() and not ln.startswith("[Taichi]")}
    assert "sod" in rows and "sedov" in rows, proc.stdout
    assert "shock tube" in rows["sod"].lower()
    assert "sedov" in rows["sedov"].lower() and "blast" in rows["sedov"].lower()
    assert RUNTIME_STARTED not in proc.stdout + proc.stderr


@pytest.mark.parametrize("args", [("--help",), ("run", "--help"), ("scenes", "--help")])
def test_help_exits_zero(args):
    proc, _ = taichi_sph(*args)
    assert proc.returncode == 0, proc.stderr
    assert "usage" in proc.stdout.lower()
    if args[0] == "run":
        assert "--set" in proc.stdout and "--out" in proc.stdout


def test_params_lists_ranges():
    proc, _ = taichi_sph("params", "sod")
    assert proc.returncode == 0, proc.stderr
    line = next(ln for ln in proc.stdout.splitlines() if ln.split() and ln.split()[0] == "n")
    assert "[10, 100000]" in line


# -------------------------------------------------------------- bad input
BAD_INPUT = {
    "unknown-scene": (["run", "nosuchscene"], ["nosuchscene", "sod", "sedov"]),
    "unknown-parameter": (["run", "sod", "--set", "nosuch=1"], ["nosuch", "n", "t_end", "gamma", "allowed"]),
    "out-of-range": (["run", "sod", "--set", "n=-5"], ["n=", "-5", "10", "100000"]),
    "not-a-number": (["run", "sod", "--set", "t_end=banana"], ["t_end", "banana"]),
    "unit-on-dimensionless": (["run", "sod", "--set", "t_end=3km"], ["t_end", "3km"]),
    "not-an-integer": (["run", "sod", "--set", "n=100.5"], ["n=", "100.5"]),
    "bad-choice": (["run", "sod", "--set", "kernel=gauss"], ["kernel", "cubic_spline", "wendland_c2"]),
    "no-equals": (["run", "sod", "--set", "n"], ["n", "key=value"]),
}


@pytest.mark.parametrize("case", list(BAD_INPUT))
def test_bad_input_exits_2_before_the_runtime_starts(case, tmp_path):
    args, must_name = BAD_INPUT[case]
    out = tmp_path / "out"
    proc, seconds = taichi_sph(*args, "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    line = error_line(proc)
    assert line.startswith("taichi-sph: error:"), line
    for word in must_name:
        assert word in line, f"{word!r} missing from: {line}"
    assert RUNTIME_STARTED not in proc.stdout + proc.stderr, "Taichi started before the input was checked"
    assert seconds < FAST_S, f"bad input took {seconds:.1f} s to report"
    assert not out.exists() and not (tmp_path / "runs").exists()


def test_unknown_scene_lists_available_ones(tmp_path):
    proc, _ = taichi_sph("run", "nosuchscene", cwd=tmp_path)
    line = error_line(proc)
    listed = line.split("available:", 1)[1]
    names = {s.strip() for s in listed.split(",")}
    assert {"sod", "sedov"} <= names


# ---------------------------------------------------------------- a run
SNAPSHOT_DATASETS = ("Coordinates", "Velocities", "Masses", "Densities", "InternalEnergies", "Pressures",
                     "SmoothingLengths", "ParticleIDs")
HEADER_ATTRIBUTES = ("Time", "NumPart_ThisFile", "Dimension", "BoxSize")


def check_run_folder(out: Path, t_end: float, n_expected_params: dict):
    summary = json.loads((out / "summary.json").read_text())
    for key in ("scene", "parameters", "n_particles", "steps", "t_end", "wall_time_s", "modules",
                "conservation", "error"):
        assert key in summary, f"summary.json lacks {key!r}"
    assert summary["scene"] == "sod"
    for k, v in n_expected_params.items():
        assert summary["parameters"][k] == v
    assert summary["t_end"] == t_end and summary["steps"] > 0 and summary["wall_time_s"] > 0
    mods = summary["modules"]
    for m in ("hydro", "ideal_gas", "cubic_spline", "leapfrog"):
        assert m in mods, mods
    assert "gravity" not in mods and not any(m.startswith("softening") for m in mods), mods
    assert set(summary["conservation"]) >= {"mass", "momentum", "angular_momentum", "energy"}
    assert summary["conservation"]["energy"] < 1e-3 and summary["conservation"]["momentum"] < 1e-12
    assert np.isfinite(summary["error"]["L1_density"])

    snaps = sorted(out.glob("snapshot_*.hdf5"))
    n_out = summary["parameters"]["n_snapshots"]
    assert [s.name for s in snaps] == [f"snapshot_{k:04d}.hdf5" for k in range(n_out + 1)]
    times = []
    for path in snaps:
        with h5py.File(path, "r") as f:
            assert "Units" in f and "Header" in f and "PartType0" in f
            header = f["Header"].attrs
            for a in HEADER_ATTRIBUTES:
                assert a in header, f"{path.name}: Header lacks {a}"
            part = f["PartType0"]
            for d in SNAPSHOT_DATASETS:
                assert d in part, f"{path.name}: PartType0 lacks {d}"
            n = summary["n_particles"]
            assert int(header["NumPart_ThisFile"][0]) == n
            assert int(np.ravel(header["Dimension"])[0]) == 1
            assert part["Coordinates"].shape[0] == n and part["Densities"].shape == (n,)
            assert np.all(np.isfinite(part["Densities"][...]))
            times.append(float(np.ravel(header["Time"])[0]))
    assert times[0] == 0.0
    assert times[-1] == t_end, f"last snapshot at t={times[-1]!r}, not exactly t_end={t_end!r}"
    assert times == sorted(times)
    return summary


def test_run_sod_writes_summary_and_snapshots(tmp_path):
    out = tmp_path / "sod-run"
    proc, _ = taichi_sph("run", "sod", "--set", "n=100", "--set", "t_end=0.02", "--out", str(out), "--quiet",
                         cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    check_run_folder(out, 0.02, {"n": 100, "t_end": 0.02})
    assert "outputs in" in proc.stdout
    assert not (tmp_path / "runs").exists()  # --out respected


def test_scene_file_runs_as_a_script(tmp_path):
    out = tmp_path / "script-run"
    proc = subprocess.run([sys.executable, str(REPO / "scenes" / "sod.py"), "--set", "n=100", "--set", "t_end=0.01",
                           "--out", str(out), "--quiet"], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    check_run_folder(out, 0.01, {"n": 100, "t_end": 0.01})


def test_scene_script_rejects_bad_input(tmp_path):
    proc = subprocess.run([sys.executable, str(REPO / "scenes" / "sod.py"), "--set", "n=-5"],
                          capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 2
    assert "n=" in error_line(proc) and RUNTIME_STARTED not in proc.stdout + proc.stderr


# ------------------------------------------------------------------ units
def test_parse_quantity_units():
    assert parse_quantity("24h", "h") == 24
    assert parse_quantity("9.3km/s", "km/s") == 9.3
    assert parse_quantity("0.89M_earth", "M_earth") == 0.89
    assert parse_quantity("1day", "h") == pytest.approx(24.0)
    assert parse_quantity("9300 m/s", "km/s") == pytest.approx(9.3)
    assert parse_quantity(2.5, "km/s") == 2.5  # plain numbers are already in the unit
    assert parse_quantity("2.5", "km/s") == 2.5
    assert parse_quantity("0.5", None) == 0.5


@pytest.mark.parametrize("text,unit", [("1 km/s", "h"), ("banana", "h"), ("3km", None), ("24h", "")])
def test_parse_quantity_rejects(text, unit):
    with pytest.raises(ValueError):
        parse_quantity(text, unit)


def test_cli_module_entry_point():
    """``python -m taichi_sph.cli`` is the same program as the console script.

    (It also prints runpy's RuntimeWarning "'taichi_sph.cli' found in sys.modules" because the
    package __init__ imports cli; ignored here, the console script is the documented entry.)
    """
    proc = subprocess.run([sys.executable, "-W", "ignore::RuntimeWarning", "-m", "taichi_sph.cli", "run",
                           "nosuchscene"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "nosuchscene" in error_line(proc)


# ---------------------------------------------------------------- the kernel cache
TINY_PROGRAM = """
import sys
from pathlib import Path
import taichi as ti
from taichi_sph import backend
backend.init()
if len(sys.argv) > 1:
    Path(sys.argv[1]).touch()  # the runtime has started
x = ti.field(ti.f64, 4)
@ti.kernel
def fill(a: ti.f64):
    for i in x:
        x[i] = a * i
fill(2.0)
print(x.to_numpy().sum())
"""


def test_a_lock_left_by_a_killed_process_does_not_disable_the_kernel_cache(tmp_path):
    """Taichi's O_EXCL cache lock, left behind (as by a SIGKILL), is cleared: no warnings, the cache is written."""
    cache = tmp_path / "cache"
    (cache / "kernels").mkdir(parents=True)
    lock = cache / "kernels" / "ticache.lock"
    lock.touch()
    os.utime(lock, (time.time() - 60, time.time() - 60))
    env = {**os.environ, "TAICHI_SPH_CACHE": str(cache)}
    program = tmp_path / "tiny.py"  # Taichi reads a kernel's source from its file
    program.write_text(TINY_PROGRAM)
    proc = subprocess.run([sys.executable, str(program)], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split()[-1] == "12.0"
    assert "Lock" not in proc.stderr and not lock.exists(), proc.stderr
    assert (cache / "kernels" / "ticache.tcb").exists()  # the compiled kernel was cached


def test_a_live_cache_lock_is_waited_for_and_a_dead_one_removed(tmp_path):
    import threading

    from taichi_sph.backend import STALE_LOCK_S, remove_stale_cache_lock

    lock = tmp_path / "ticache.lock"
    lock.touch()
    threading.Timer(0.3, lock.unlink).start()  # a live holder releases its lock
    t0 = time.perf_counter()
    remove_stale_cache_lock(tmp_path)
    assert 0.25 < time.perf_counter() - t0 < STALE_LOCK_S

    lock.touch()  # nobody releases this one
    t0 = time.perf_counter()
    remove_stale_cache_lock(tmp_path)
    assert not lock.exists() and time.perf_counter() - t0 > STALE_LOCK_S - 0.2

    remove_stale_cache_lock(tmp_path)  # no lock: returns at once


def test_the_runtime_starts_under_the_cache_guard(tmp_path):
    """A process whose Taichi runtime starts waits while another holds the cache's guard (an flock), so
    two processes never contend for Taichi's own cache lock (which gives up after 0.2 s, with warnings)."""
    import fcntl

    cache = tmp_path / "cache"
    (cache / "kernels").mkdir(parents=True)
    guard = cache / "kernels" / "ticache.lock.guard"
    program = tmp_path / "tiny.py"
    program.write_text(TINY_PROGRAM)
    fd = os.open(guard, os.O_RDWR | os.O_CREAT, 0o644)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        started = tmp_path / "started"
        proc = subprocess.Popen([sys.executable, str(program), str(started)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, env={**os.environ, "TAICHI_SPH_CACHE": str(cache)})
        deadline = time.time() + 60
        while not any(Path(f"/proc/{proc.pid}/fd/{n}").resolve() == guard.resolve()
                      for n in os.listdir(f"/proc/{proc.pid}/fd")):  # the child has reached its guard
            assert proc.poll() is None and time.time() < deadline, "the child never opened the guard"
            time.sleep(0.02)
        time.sleep(1.0)
        assert proc.poll() is None and not started.exists(), "the runtime started while the guard was held"
    finally:
        os.close(fd)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0 and out.split()[-1] == "12.0", err
    assert "Lock" not in err, err
