"""Parameter sweeps of a scene: one ``taichi-sph run`` per grid point, executed with Dask.

    taichi-sph sweep SCENE --grid key=v1,v2,... [--grid key=start:stop:count ...]
                           [--set key=value ...] [--out DIR] [--scheduler ADDRESS] [--workers N]

The points are the cartesian product of the ``--grid`` values (``start:stop:count``
is ``numpy.linspace``, end points included; values may carry units, e.g.
``v_imp=7km/s:11km/s:5``), each combined with the fixed ``--set`` values. Every
point is checked against the scene's parameters before anything runs (bad key or
value: one line on stderr, exit code 2, like ``taichi-sph run``).

Layout of DIR (default ``sweeps/SCENE``)::

    DIR/sweep.json                      the sweep's definition (scene, grid, sets, points)
    DIR/sweep.csv                       one row per point, rewritten (atomically) after every run
    DIR/runs/<k1>=<v1>_<k2>=<v2>/       an ordinary ``taichi-sph run`` folder per point
                                        (snapshots, summary.json) + sweep_stdout.log, sweep_stderr.log

Each point runs as ``python -m taichi_sph.cli run SCENE --out RUNDIR --quiet --set ...``
in a subprocess on a Dask worker (one Taichi runtime per process; a crash takes
down only that run). Re-running the same command is a resume: points whose
``summary.json`` says ``completed`` are skipped, points whose run folder holds
checkpoints (``RUNDIR/checkpoints/``) are continued with ``run --resume`` (when the
run command supports it; otherwise they are re-run from scratch and the
``note`` column says so), failed and missing points are run again. A failed run
(non-zero exit) is recorded with the last lines of its stderr and does not stop
the sweep. Exit code: 0 all points completed, 3 some failed, 2 bad input, 130
interrupted.

sweep.csv columns: the grid parameters (resolved values, in the parameter's unit),
``run`` (the folder name), ``status`` (completed / failed / missing), ``action``
(ran / resumed / restarted / skipped / not run), the scene's ``impact`` metrics and
``error`` metrics (summary.json keys, scalars only), ``conservation_<quantity>``
(relative change), ``wall_time_s``, ``steps``, ``n_particles``, ``exit_code``,
``message`` (why a run failed) and ``note``.

Where it runs
-------------
Without ``--scheduler`` a ``LocalCluster`` is started on this machine: with GPUs
(``nvidia-smi -L``; ``CUDA_VISIBLE_DEVICES`` respected) one worker per GPU, each
seeing only its own GPU through ``CUDA_VISIBLE_DEVICES``, and runs default to
``--arch cuda``; CPU-only, ``max(1, cores // 2)`` single-threaded workers (or
``--workers N``), each run limited to ``cores // N`` Taichi threads
(``TI_CPU_MAX_NUM_THREADS``; ``--threads-per-run`` overrides).

``--scheduler tcp://host:port`` sends the runs to an existing Dask cluster
instead. Every worker must see the same file system as DIR (runs write there, and
resuming needs the files) and have taichi-sph installed. A worker should
execute one run at a time (``--nthreads 1``) as each run threads internally; a run
then uses the CPUs the worker process may use (its affinity, e.g. the Slurm job's
cores) divided by the worker's threads.

"""
from __future__ import annotations

import argparse
import csv
import importlib
import itertools
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from .params import ParameterError, parse_assignments

EXIT_BAD_INPUT = 2
EXIT_RUN_FAILED = 3
EXIT_INTERRUPTED = 130

#: Shown in the module docstring, ``taichi-sph sweep --help`` and the README.
CLUSTER_DOC = """\
Running a sweep on a cluster
----------------------------
The sweep client (``taichi-sph sweep``) only schedules; the runs execute on Dask
workers, each run in its own ``python -m taichi_sph.cli run`` subprocess. The
workers need taichi-sph installed (same version) and the sweep's output folder
on a shared file system (runs write there; resuming reads it). Give each worker
one thread (one run at a time) and the cores or GPU a run should use.

Slurm with dask-jobqueue (``pip install dask-jobqueue``), from a Python session
on the login node (keep it running, e.g. in tmux, for the sweep's duration)::

    import dask
    from dask_jobqueue import SLURMCluster
    dask.config.set({"distributed.scheduler.worker-saturation": 1.0})  # no run queues behind another
    cluster = SLURMCluster(
        queue="compute", account="myproject",
        cores=1, processes=1,          # one Dask worker thread = one run at a time
        job_cpu=32,                    # the cores each run may use (Slurm --cpus-per-task)
        memory="64GB", walltime="24:00:00",
        job_script_prologue=["source /path/to/taichi-sph/.venv/bin/activate"],
        # GPU nodes instead: job_extra_directives=["--gres=gpu:1"] (Slurm sets
        # CUDA_VISIBLE_DEVICES per job) and `taichi-sph sweep ... --arch cuda`
    )
    cluster.scale(jobs=8)              # 8 Slurm jobs = 8 runs at a time (or cluster.adapt(maximum_jobs=8))
    print(cluster.scheduler_address)   # e.g. tcp://10.1.2.3:8786

then, in another shell on the login node (same file system)::

    taichi-sph sweep benz1986 --grid mass_ratio=0.08:0.24:9 \\
        --out /scratch/me/mass_ratio --scheduler tcp://10.1.2.3:8786

or do both in one script with the Python API::

    from taichi_sph.sweep import run_sweep
    run_sweep("benz1986", {"mass_ratio": "0.08:0.24:9"}, out="/scratch/me/mass_ratio",
              scheduler=cluster.scheduler_address)

Started by hand (any machines that can reach each other, e.g. inside one Slurm
allocation: ``srun``, ``ssh``)::

    DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION=1.0 dask scheduler --port 8786   # on host A
    dask worker tcp://hostA:8786 --nworkers 1 --nthreads 1       # on each compute node
    CUDA_VISIBLE_DEVICES=0 dask worker tcp://hostA:8786 --nthreads 1 --name gpu0   # one per GPU
    CUDA_VISIBLE_DEVICES=1 dask worker tcp://hostA:8786 --nthreads 1 --name gpu1
    taichi-sph sweep SCENE --grid ... --out /shared/dir --scheduler tcp://hostA:8786 [--arch cuda]

A worker with several threads would run that many simulations at once; set
``--threads-per-run`` (or ``TAICHI_SPH_THREADS`` on the worker) to split the cores.
If the client or the allocation dies, re-run the same ``taichi-sph sweep``
command (with a new ``--scheduler`` address): finished points are skipped,
interrupted ones resume from their checkpoints.
"""

__doc__ += CLUSTER_DOC

COMPLETED, FAILED, MISSING = "completed", "failed", "missing"
CONSERVATION_KEYS = ("mass", "momentum", "angular_momentum", "energy")
MESSAGE_LINES = 6

_NUMBER_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")
_UNSAFE = re.compile(r"[^A-Za-z0-9._+\-=]+")


def cluster_doc() -> str:
    """How to run a sweep on Slurm (dask-jobqueue) or a hand-started Dask cluster (for the README)."""
    return CLUSTER_DOC


# ------------------------------------------------------------------ the grid
def _format_number(x: float) -> str:
    return f"{x:.10g}"


def parse_values(spec: str, key: str = "?") -> list[str]:
    """``"1,2,3"`` -> ``["1", "2", "3"]``; ``"0.08:0.24:9"`` -> 9 values, end points included.

    ``start:stop:count`` may carry a unit on either end (``7km/s:11km/s:5``); the values
    stay strings, converted later by the scene's parameter declarations.
    """
    spec = spec.strip()
    parts = spec.split(":")
    if len(parts) == 3:
        m0, m1 = _NUMBER_UNIT.match(parts[0]), _NUMBER_UNIT.match(parts[1])
        try:
            count = int(parts[2].strip())
        except ValueError:
            count = None
        if m0 and m1 and count is not None:
            u0, u1 = m0.group(2), m1.group(2)
            if u0 and u1 and u0 != u1:
                raise ParameterError(f"--grid {key}={spec}: start and stop have different units ({u0!r}, {u1!r})")
            if count < 1:
                raise ParameterError(f"--grid {key}={spec}: count must be at least 1")
            import numpy as np

            unit = u0 or u1
            return [_format_number(v) + unit for v in np.linspace(float(m0.group(1)), float(m1.group(1)), count)]
    values = [v.strip() for v in spec.split(",")]
    if not spec or any(v == "" for v in values):
        raise ParameterError(f"--grid {key}={spec!r}: expected v1,v2,... or start:stop:count")
    return values


def parse_grid(items) -> dict[str, list[str]]:
    """``["n=50,100", "b=0.5:0.7:3"]`` -> ``{"n": ["50", "100"], "b": ["0.5", "0.6", "0.7"]}``."""
    grid: dict[str, list[str]] = {}
    for item in items or ():
        if "=" not in item:
            raise ParameterError(f"--grid {item!r}: expected key=v1,v2,... or key=start:stop:count")
        key, spec = item.split("=", 1)
        key = key.strip()
        if not key:
            raise ParameterError(f"--grid {item!r}: missing parameter name")
        if key in grid:
            raise ParameterError(f"--grid {key} given twice")
        grid[key] = parse_values(spec, key)
    return grid


def _normalise_grid(grid) -> dict[str, list[str]]:
    """The Python API's grid: key -> list of values, or a ``"v1,v2"`` / ``"a:b:n"`` string."""
    if isinstance(grid, (list, tuple)):
        return parse_grid(grid)
    out = {}
    for key, values in dict(grid).items():
        if isinstance(values, str):
            out[key] = parse_values(values, key)
        else:
            vals = list(values.tolist() if hasattr(values, "tolist") else values)
            out[key] = [_format_number(v) if isinstance(v, float) else str(v) for v in vals]
        if not out[key]:
            raise ParameterError(f"grid {key}: no values")
    return out


def expand_grid(grid: dict[str, list[str]]) -> list[dict[str, str]]:
    """The cartesian product, the first key varying slowest."""
    keys = list(grid)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(grid[k] for k in keys))]


def _safe(text: str) -> str:
    return _UNSAFE.sub("_", str(text)).strip("_") or "_"


def point_name(point: dict[str, str]) -> str:
    """The run folder of a point: ``key1=v1_key2=v2`` with file-system-safe characters."""
    name = "_".join(f"{_safe(k)}={_safe(v)}" for k, v in point.items()) or "default"
    if len(name) > 150:
        import hashlib

        name = name[:130] + "_" + hashlib.sha1(json.dumps(point, sort_keys=True).encode()).hexdigest()[:10]
    return name


def point_names(points: list[dict[str, str]]) -> list[str]:
    """Unique folder names (a short hash is appended where sanitising made two names equal)."""
    import hashlib

    names = [point_name(p) for p in points]
    dup = {n for n in names if names.count(n) > 1}
    return [n + "_" + hashlib.sha1(json.dumps(p, sort_keys=True).encode()).hexdigest()[:8] if n in dup else n
            for n, p in zip(names, points)]


# --------------------------------------------------------------- validation
@dataclass
class SweepPlan:
    """A validated sweep: the scene, the points and where their runs go."""

    scene: str  # as passed to ``taichi-sph run`` (a name, or an absolute path)
    scene_name: str
    grid: dict[str, list[str]]
    sets: dict[str, str]
    points: list[dict[str, str]]
    names: list[str]
    resolved: list[dict]  # the scene's parameters per point, resolved
    out: Path

    def rundir(self, i: int) -> Path:
        return self.out / "runs" / self.names[i]


def plan_sweep(scene, grid, sets=None, out=None) -> SweepPlan:
    """Check the scene, the grid and every point against the scene's parameters (raises ParameterError)."""
    from .scene import load_scene

    grid = _normalise_grid(grid)
    if not grid:
        raise ParameterError("a sweep needs at least one --grid key=v1,v2,...")
    if isinstance(sets, dict):
        sets = {str(k): str(v) for k, v in sets.items()}
    else:
        sets = parse_assignments(sets)
    both = [k for k in grid if k in sets]
    if both:
        raise ParameterError(f"parameter {both[0]!r} given both in --grid and --set")
    sc = load_scene(scene)
    known = [p.name for p in sc.parameters]
    for key in [*grid, *sets]:
        if key not in known:
            raise ParameterError(f"unknown parameter {key!r}; allowed: {', '.join(known)}")
    points = expand_grid(grid)
    resolved = [sc.resolve({**sets, **pt}) for pt in points]
    path = Path(str(scene))
    scene_ref = str(path.resolve()) if path.suffix == ".py" and path.exists() else str(scene)
    out = Path(out) if out else Path("sweeps") / sc.name
    return SweepPlan(scene_ref, sc.name, grid, sets, points, point_names(points), resolved, out.resolve())


# --------------------------------------------------------------- on a worker
_RESUME_SUPPORTED: dict[str, bool] = {}
_RESUME_LOCK = threading.Lock()


def run_supports_resume(python: str = sys.executable) -> bool:
    """Whether ``taichi-sph run`` here accepts ``--resume`` (asked once per process)."""
    with _RESUME_LOCK:
        if python not in _RESUME_SUPPORTED:
            try:
                proc = subprocess.run([python, "-m", "taichi_sph.cli", "run", "--help"], capture_output=True,
                                      text=True, timeout=120)
                _RESUME_SUPPORTED[python] = "--resume" in proc.stdout
            except (OSError, subprocess.SubprocessError):
                _RESUME_SUPPORTED[python] = False
        return _RESUME_SUPPORTED[python]


def read_summary(rundir) -> dict | None:
    try:
        with open(Path(rundir) / "summary.json") as f:
            data = json.load(f)
        return data if isinstance(data, dict) else None
    except (OSError, ValueError):
        return None


def is_finished(rundir) -> bool:
    """A run is finished when its summary.json exists with status "completed"."""
    s = read_summary(rundir)
    return bool(s) and s.get("status") == COMPLETED


def has_checkpoints(rundir) -> bool:
    ck = Path(rundir) / "checkpoints"
    return ck.is_dir() and any(ck.iterdir())


def how_to_start(rundir) -> tuple[str, bool, str]:
    """(action, resume?, note) for an unfinished run folder: resume from checkpoints when possible."""
    if not has_checkpoints(rundir):
        return "ran", False, ""
    if run_supports_resume():
        return "resumed", True, ""
    return "restarted", False, "checkpoints found but `taichi-sph run` has no --resume: re-ran from scratch"


def run_command(task: dict, resume: bool) -> list[str]:
    """The ``taichi-sph run`` command line of a task (see :func:`execute_point`)."""
    cmd = [sys.executable, "-m", "taichi_sph.cli", "run", task["scene"], "--out", task["rundir"], "--quiet"]
    for key, value in task["sets"].items():
        cmd += ["--set", f"{key}={value}"]
    if task.get("arch"):
        cmd += ["--arch", task["arch"]]
    if task.get("precision"):
        cmd += ["--precision", task["precision"]]
    cmd.append("--resume" if resume else "--overwrite")  # the folder is the sweep's own
    return cmd


def _threads_for_run(task: dict) -> int | None:
    if task.get("threads"):
        return int(task["threads"])
    if os.environ.get("TAICHI_SPH_THREADS"):
        return int(os.environ["TAICHI_SPH_THREADS"])
    try:  # a remote worker: its CPUs shared among its threads (= concurrent runs)
        from distributed import get_worker

        w = get_worker()
        nthreads = getattr(getattr(w, "state", None), "nthreads", None) or getattr(w, "nthreads", 1)
    except (ImportError, ValueError):
        nthreads = 1
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    return max(1, cores // max(1, int(nthreads)))


def _die_with_parent():  # pragma: no cover - runs in the child between fork and exec
    """Linux: the run gets SIGTERM (a checkpoint-and-exit signal) if the worker dies under it: not SIGINT,
    which the worker sends on its way out (execute_point), since the same signal twice aborts a run at once."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except Exception:
        pass


def _tail(path: Path, lines: int = MESSAGE_LINES) -> str:
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return ""
    keep = [ln.strip() for ln in text.splitlines()
            if ln.strip() and not ln.startswith("[Taichi]") and "found in sys.modules" not in ln
            and not ln.startswith("warn(RuntimeWarning(msg))") and not set(ln.strip()) <= set("^~ ")]
    if any(ln.startswith("Traceback") for ln in keep):  # the exception, then where it was raised
        where = [ln for ln in keep if ln.startswith('File "')]
        return keep[-1] + (f" | at {where[-1]}" if where else "")
    return " | ".join(keep[-lines:])


def _brief(summary: dict | None) -> dict | None:
    """The part of summary.json that goes into sweep.csv (no histories)."""
    if not summary:
        return None
    keys = ("status", "failure", "impact", "error", "conservation", "wall_time_s", "steps", "n_particles", "t",
            "t_end")
    return {k: summary.get(k) for k in keys if k in summary}


def execute_point(task: dict) -> dict:
    """Run one point (on a Dask worker): skip if finished, resume if checkpointed, else run.

    ``task``: scene, rundir, sets (all parameters of the point as strings), arch,
    precision, threads. Returns name, status, action, exit_code, message, note, summary.
    """
    rundir = Path(task["rundir"])
    result = {"name": task["name"], "action": "skipped", "exit_code": None, "message": "", "note": ""}
    if is_finished(rundir):
        return {**result, "status": COMPLETED, "summary": _brief(read_summary(rundir))}
    rundir.mkdir(parents=True, exist_ok=True)
    result["action"], resume, result["note"] = how_to_start(rundir)
    if not resume:  # a stale summary of an earlier failed attempt must not outlive this one
        (rundir / "summary.json").unlink(missing_ok=True)
    env = dict(os.environ)
    threads = _threads_for_run(task)
    if threads:
        env["TI_CPU_MAX_NUM_THREADS"] = str(threads)
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            env[var] = str(threads)
    env.update(task.get("env") or {})
    cmd = run_command(task, resume)
    with open(rundir / "sweep_stdout.log", "w") as out, open(rundir / "sweep_stderr.log", "w") as err:
        out.write("$ " + " ".join(cmd) + "\n")
        out.flush()
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, env=env, cwd=task.get("cwd") or None,
                                preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None)
        try:
            rc = proc.wait()
        except BaseException:
            proc.send_signal(signal.SIGINT)
            proc.wait()
            raise
    summary = read_summary(rundir)
    result["exit_code"] = rc
    if rc == 0 and summary and summary.get("status") == COMPLETED:
        result["status"] = COMPLETED
    else:
        result["status"] = FAILED
        msg = _tail(rundir / "sweep_stderr.log")
        if summary and summary.get("failure") and summary["failure"] not in msg:
            msg = f"{summary['failure']} | {msg}" if msg else summary["failure"]
        if rc == 0:
            msg = msg or "run exited 0 without a completed summary.json"
        result["message"] = f"exit code {rc}: {msg}" if msg else f"exit code {rc}"
    result["summary"] = _brief(summary)
    return result


# ------------------------------------------------------------------ the table
def _scalar(v):
    return isinstance(v, (int, float, str, bool)) or v is None


def make_row(plan: SweepPlan, i: int, result: dict | None) -> dict:
    """One sweep.csv row: grid parameters, status, metrics, costs, message."""
    row = {k: plan.resolved[i][k] for k in plan.grid}
    row["run"] = plan.names[i]
    if result is None:  # not run by this invocation: whatever is on disk
        summary = _brief(read_summary(plan.rundir(i)))
        if summary and summary.get("status") == COMPLETED:
            status, action, message = COMPLETED, "skipped", ""
        elif summary:
            status, action, message = FAILED, "not run", summary.get("failure") or "summary.json status " + str(
                summary.get("status"))
        else:
            status, action, message = MISSING, "not run", ""
        result = {"status": status, "action": action, "message": message, "note": "", "exit_code": None,
                  "summary": summary}
    summary = result.get("summary") or {}
    row["status"] = result["status"]
    row["action"] = result.get("action", "")
    for block in ("impact", "error"):
        for k, v in (summary.get(block) or {}).items():
            if _scalar(v) and k not in row:
                row[k] = v
    cons = summary.get("conservation") or {}
    for k in [*CONSERVATION_KEYS, *(k for k in cons if k not in CONSERVATION_KEYS)]:
        row[f"conservation_{k}"] = cons.get(k)
    for k in ("wall_time_s", "steps", "n_particles"):
        row[k] = summary.get(k)
    row["exit_code"] = result.get("exit_code")
    row["message"] = result.get("message", "")
    row["note"] = result.get("note", "")
    return row


_TAIL_COLUMNS = [*(f"conservation_{k}" for k in CONSERVATION_KEYS), "wall_time_s", "steps", "n_particles",
                 "exit_code", "message", "note"]


def write_csv_atomic(path: Path, rows: list[dict], first: list[str]) -> Path:
    """Rows to CSV via a temporary file and ``os.replace`` (readers never see half a file)."""
    path = Path(path)
    columns = list(first)
    middle = []
    for row in rows:
        for k in row:
            if k not in columns and k not in middle and k not in _TAIL_COLUMNS:
                middle.append(k)
    tail = [c for c in _TAIL_COLUMNS if c not in columns]
    columns += middle + tail
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
            w.writeheader()
            for row in rows:
                w.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in columns})
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


# ---------------------------------------------------------------- the cluster
def detect_gpus() -> list[str]:
    """GPU ids for CUDA_VISIBLE_DEVICES: those already visible if set, else ``nvidia-smi -L``'s."""
    visible = os.environ.get("CUDA_VISIBLE_DEVICES")
    if visible is not None:
        return [g.strip() for g in visible.split(",") if g.strip() and g.strip() != "-1"]
    if not shutil.which("nvidia-smi"):
        return []
    try:
        proc = subprocess.run(["nvidia-smi", "-L"], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return []
    if proc.returncode != 0:
        return []
    return [str(i) for i, ln in enumerate(ln for ln in proc.stdout.splitlines() if ln.startswith("GPU "))]


def local_layout(workers: int | None = None, threads_per_run: int | None = None, arch: str | None = None) -> dict:
    """How a LocalCluster is laid out here: n_workers, gpus (one per worker, or []), threads per run, arch."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    want_cpu = (arch or os.environ.get("TAICHI_SPH_ARCH")) == "cpu"
    gpus = [] if want_cpu else detect_gpus()
    if gpus:
        n = workers or len(gpus)
        return {"n_workers": n, "gpus": [gpus[i % len(gpus)] for i in range(n)],
                "threads": threads_per_run or max(1, cores // n), "arch": arch or "cuda", "cores": cores}
    n = workers or max(1, cores // 2)
    return {"n_workers": n, "gpus": [], "threads": threads_per_run or max(1, cores // n), "arch": arch,
            "cores": cores}


def start_local_cluster(layout: dict):
    """A LocalCluster of single-threaded worker processes (one per GPU with its CUDA_VISIBLE_DEVICES)."""
    import dask
    from distributed import LocalCluster, Nanny, Scheduler, SpecCluster

    # one task per worker thread at a time: a long run must not queue behind another on a busy worker
    with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}):
        if layout["gpus"]:
            workers = {f"gpu{i}-{g}": {"cls": Nanny, "options": {"nthreads": 1, "memory_limit": 0,
                                                                 "env": {"CUDA_VISIBLE_DEVICES": g}}}
                       for i, g in enumerate(layout["gpus"])}
            return SpecCluster(workers=workers, silence_logs=40,
                               scheduler={"cls": Scheduler, "options": {"dashboard_address": None}})
        return LocalCluster(n_workers=layout["n_workers"], threads_per_worker=1, processes=True,
                            dashboard_address=None, memory_limit=0, silence_logs=40)


# -------------------------------------------------------------------- sweeping
@dataclass
class SweepResult:
    out: Path
    csv: Path
    rows: list[dict]
    interrupted: bool = False
    counts: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.interrupted and all(r["status"] == COMPLETED for r in self.rows)


def run_sweep(scene, grid, *, sets=None, out=None, scheduler=None, workers=None, threads_per_run=None,
              arch=None, precision=None, progress=True, cwd=None) -> SweepResult:
    """Run (or resume) a sweep; the Python API behind ``taichi-sph sweep``.

    ``grid``: parameter -> list of values, or a ``"v1,v2"`` / ``"start:stop:count"`` string
    (or the CLI's list of ``"key=..."`` strings); ``sets``: fixed parameters (dict or
    ``["key=value"]``); ``scheduler``: address of a running Dask scheduler (default: a
    LocalCluster here, see :func:`local_layout`). Raises ParameterError on bad input
    before anything runs. Returns the rows of ``out/sweep.csv``.
    """
    plan = plan_sweep(scene, grid, sets, out)
    (plan.out / "runs").mkdir(parents=True, exist_ok=True)
    from .io.atomic import write_json_atomic

    write_json_atomic(plan.out / "sweep.json", {
        "scene": plan.scene, "grid": plan.grid, "sets": plan.sets,
        "points": [{"run": n, **p} for n, p in zip(plan.names, plan.points)],
    })
    csv_path = plan.out / "sweep.csv"
    results: dict[int, dict] = {}

    def write():
        rows = [make_row(plan, i, results.get(i)) for i in range(len(plan.points))]
        write_csv_atomic(csv_path, rows, [*plan.grid, "run", "status", "action"])
        return rows

    todo = [i for i in range(len(plan.points)) if not is_finished(plan.rundir(i))]
    interrupted = False
    if todo:
        layout = None if scheduler else local_layout(workers, threads_per_run, arch)
        run_arch = arch if scheduler else layout["arch"]
        threads = threads_per_run if scheduler else layout["threads"]
        tasks = {i: {"name": plan.names[i], "scene": plan.scene, "rundir": str(plan.rundir(i)),
                     "sets": {**plan.sets, **plan.points[i]}, "arch": run_arch, "precision": precision,
                     "threads": threads, "cwd": str(cwd) if cwd else None} for i in todo}
        write()
        interrupted = _execute(tasks, results, write, scheduler, layout, progress, len(plan.points))
    rows = write()
    counts = {s: sum(r["status"] == s for r in rows) for s in (COMPLETED, FAILED, MISSING)}
    return SweepResult(plan.out, csv_path, rows, interrupted, counts)


def _execute(tasks, results, write, scheduler, layout, progress, n_points) -> bool:
    """Submit the tasks, gather as they finish; True if interrupted (Ctrl-C)."""
    from distributed import Client, as_completed
    from tqdm.auto import tqdm

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = start_local_cluster(layout)
        client = Client(cluster)
    # by reference to the importable module (not ``__main__`` under ``python -m taichi_sph.sweep``)
    fn = importlib.import_module("taichi_sph.sweep").execute_point
    bar = None
    try:
        futures = {}
        for i, task in tasks.items():  # in grid order: the scheduler starts them in this order
            fut = client.submit(fn, task, key=f"taichi-sph-run-{task['name']}-{uuid.uuid4().hex[:8]}",
                                pure=False, priority=len(tasks) - len(futures), retries=0)
            futures[fut] = i
        where = scheduler or (f"{len(layout['gpus'])} GPU workers" if layout["gpus"] else
                              f"{layout['n_workers']} local workers x {layout['threads']} threads")
        bar = tqdm(total=len(futures), desc=f"sweep ({n_points - len(tasks)} done before, {where})", unit="run",
                   disable=not progress, dynamic_ncols=True)
        for fut in as_completed(list(futures)):
            i = futures[fut]
            try:
                res = fut.result()
            except Exception as exc:  # the task itself broke (worker lost, ...): the run failed
                res = {"name": tasks[i]["name"], "status": FAILED, "action": "ran", "exit_code": None,
                       "message": f"{type(exc).__name__}: {exc}".splitlines()[0], "note": "",
                       "summary": _brief(read_summary(tasks[i]["rundir"]))}
            results[i] = res
            if res["status"] != COMPLETED and bar is not None:
                bar.write(f"{res['name']}: {res['status']}: {res['message'][:300]}", file=sys.stderr)
            write()
            bar.update(1)
        return False
    except KeyboardInterrupt:
        return True
    finally:
        if bar is not None:
            bar.close()
        try:
            client.close()
            if cluster is not None:
                cluster.close()
        except Exception:  # closing a half-dead cluster must not hide the result
            pass


# ------------------------------------------------------------------------ CLI
def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The ``taichi-sph sweep`` arguments (SCENE and options) on ``ap``."""
    ap.add_argument("scene", help="scene name (see `taichi-sph scenes`) or path to a scene file")
    ap.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...|KEY=START:STOP:COUNT",
                    help="a swept parameter: a list of values or numpy.linspace(START, STOP, COUNT); repeat "
                         "for a cartesian product; values may carry units (v_imp=7km/s:11km/s:5)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="a parameter fixed for all runs")
    ap.add_argument("--out", type=Path, default=None, help="sweep folder (default sweeps/SCENE)")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="address of a running Dask scheduler (tcp://host:port); default: a local cluster")
    ap.add_argument("--workers", type=int, default=None, metavar="N",
                    help="local workers (default: one per GPU, or max(1, cores // 2) on CPUs)")
    ap.add_argument("--threads-per-run", type=int, default=None, metavar="N",
                    help="Taichi CPU threads per run (default: cores // workers)")
    ap.add_argument("--arch", choices=("cpu", "cuda", "auto"), default=None,
                    help="Taichi backend of the runs (default cpu; cuda on a local cluster with GPUs)")
    ap.add_argument("--precision", choices=("f64", "f32"), default=None, help="floating point (default f64)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")


def check_layout(workers: int | None = None, threads_per_run: int | None = None) -> None:
    """ValueError naming the option when ``--workers`` or ``--threads-per-run`` is below 1."""
    for name, value in (("--workers", workers), ("--threads-per-run", threads_per_run)):
        if value is not None and value < 1:
            raise ValueError(f"{name}={value}: must be at least 1")


def run(args) -> int:
    """``taichi-sph sweep``: 0 all completed, 3 some failed, 2 bad input, 130 interrupted."""
    try:
        check_layout(args.workers, args.threads_per_run)
    except ValueError as exc:
        print(f"taichi-sph: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        result = run_sweep(args.scene, args.grid, sets=args.sets, out=args.out, scheduler=args.scheduler,
                           workers=args.workers, threads_per_run=args.threads_per_run, arch=args.arch,
                           precision=args.precision, progress=not args.quiet)
    except ParameterError as exc:
        print(f"taichi-sph: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    c = result.counts
    print(f"sweep: {c[COMPLETED]} completed, {c[FAILED]} failed, {c[MISSING]} missing"
          f"{' (interrupted)' if result.interrupted else ''}; table in {result.csv}")
    for row in result.rows:
        if row["status"] == FAILED:
            print(f"  failed: {row['run']}: {row['message'][:300]}")
    if result.interrupted:
        return EXIT_INTERRUPTED
    return 0 if result.ok else EXIT_RUN_FAILED


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="taichi-sph sweep", description=__doc__.split("\n\n")[0],
                                 epilog=CLUSTER_DOC, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(ap)
    return run(ap.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
