"""Run a scene: the Python API behind ``taichi-sph run``.

    >>> import taichi_sph as ts
    >>> sim = ts.Simulation.from_scene("sod", n=200)
    >>> summary = sim.run(out="runs/sod")
    >>> rho = sim.particles()["rho"]

The loop steps the integrator to each output time exactly, writes snapshots
(HDF5, SWIFT layout), checks every step for NaN/inf and time-step collapse,
and ends with ``summary.json`` (conservation, errors, counters).

Run directory (``out``)
-----------------------
``run.json``
    command line, scene, resolved parameters, arch, precision, device, versions
    (taichi-sph, taichi, numpy, h5py, python), git revision, start time; one
    entry in ``sessions`` per start or resume.
``log.txt``
    plain-text progress every ``log_every`` steps or ``log_wall`` seconds (step,
    simulated time, dt, steps/s, ETA) and messages (snapshots, checkpoints,
    resume, failure, interruption).
``snapshot_NNNN.hdf5``, ``summary.json``
    as before.
``checkpoints/checkpoint_NNNNNN.h5``
    the whole state every ``checkpoint_every`` steps and/or ``checkpoint_wall``
    seconds, at step boundaries (see :mod:`taichi_sph.io.checkpoint`); the last
    two are kept. ``run(out, resume=True)`` continues from the newest valid one
    and, on the CPU, ends bit-identical to a run never interrupted: every
    particle field (a, du/dt, rho, h and the integrator's own fields included)
    and the integrator's ``state()`` are restored exactly, and
    ``integrator.resume()`` runs in place of ``start()``: it derives the next
    step from the restored fields, and the rates are not recomputed.
``failure.json``
    written when the run fails (:class:`RunFailure`: NaN/inf, time-step
    collapse, ...): message, step, time, the particle and its full state.
    The snapshots written before the failure are kept.

SIGINT (Ctrl-C) and SIGTERM stop the run at the next step boundary after
writing a checkpoint (:class:`RunInterrupted`); the same signal again aborts at once.
"""
import copy
import math
import sys
import time
from pathlib import Path

import numpy as np

from .. import backend
from ..integrators import make_integrator
from ..io.atomic import write_json_atomic
from ..io.checkpoint import (
    ResumeError,
    RunDirLocked,
    check_resumable,
    checkpoint_path,
    finite_or_str,
    latest_checkpoint,
    lock_run_dir,
    remove_temporaries,
    restore_particles,
    write_checkpoint,
)
from ..particles import check_particles
from ..scene import Setup, load_scene
from ..system import RunFailure, System
from ..units import DIMENSIONLESS
from .failure import failure_record
from .folder import RunDirError, check_out_folder, clear_earlier_run
from .log import RunLog, fmt_duration, now_iso
from .provenance import __version__, git_revision, session_record, write_run_json
from .signals import RunInterrupted, StopSignals
from .summary import run_summary

__all__ = ["Simulation", "RunFailure", "RunInterrupted", "ResumeError", "RunDirError", "RunDirLocked"]


#: Default time-step floor, as a fraction of the run's first step (see :meth:`Simulation.run`).
DT_FLOOR = 1e-4


class Simulation:
    """One run of a :class:`~taichi_sph.scene.Setup`."""

    def __init__(self, setup: Setup, *, name="run", parameters=None, arch=None, precision=None, progress=True):
        self.backend = backend.init(arch, precision)
        self.setup = setup
        self.name = name
        self.parameters = dict(parameters or {})
        self.progress = progress
        physics = setup.physics
        arrays = dict(setup.particles)
        check_particles(arrays, physics.dim, where=f"scene {name}")
        n = len(arrays["m"])
        arrays.setdefault("id", np.arange(n))
        extra = [k for k in ("u", "mat", "origin") if k in arrays]
        self.system = System(physics, n, setup.units or DIMENSIONLESS, extra_fields=extra)
        self.integrator = make_integrator(physics.integrator, self.system)
        self._integrator_start = copy.deepcopy(self.integrator.state())  # counters at zero, for reset()
        self.out: Path | None = None
        self.reset(arrays)
        self.last_checkpoint: Path | None = None
        self._last_ckpt_step = -1
        self._stop = StopSignals()
        self._log: RunLog | None = None
        self._pending: list[str] = []

    def reset(self, arrays: dict) -> None:
        """Load a new particle state (numpy arrays in internal units, the setup's fields and count; IDs
        0..n-1 unless given) and set the clock back to 0, keeping the compiled kernels and fields: the
        next :meth:`run` starts from it (settling a planet in rounds reuses one run this way)."""
        count = len(arrays["m"])
        if self.system.p.n and count != self.system.p.n:
            raise ValueError(f"reset: {count} particles, this run has {self.system.p.n}")
        arrays = {"id": np.arange(count), **arrays}
        real = self.backend.numpy_real
        self.system.p.load({k: np.asarray(v, dtype=np.int32 if k in ("id", "mat", "origin") else real)
                            for k, v in arrays.items()})
        self.integrator.restore(copy.deepcopy(self._integrator_start))
        self.system.rate_evaluations = 0
        self.t = 0.0
        self.steps = 0
        self.history: list[dict] = []
        self.monitor_history: dict[str, list[dict]] = {}
        self.snapshots: list[str] = []
        self.next_output = 1  # index of the next snapshot in the output schedule
        self.wall_used = 0.0  # wall-clock seconds of earlier sessions (restored from a checkpoint)
        self.dt_min_seen = math.inf
        self.dt_first = None  # the first step of the run: the time-step floor is a fraction of it
        self.restarts = 0

    @classmethod
    def from_scene(cls, scene, *, arch=None, precision=None, progress=True, **overrides):
        """Load a scene by name or path, resolve parameters (``overrides``), build the setup."""
        sc = load_scene(scene)
        params = sc.resolve(overrides)
        backend.init(arch, precision)
        return cls(sc.setup(params), name=sc.name, parameters=params, progress=progress)

    # ------------------------------------------------------------------ state
    def particles(self) -> dict[str, np.ndarray]:
        """The particles now, as numpy arrays in internal units, keyed by field name, in ID order
        (the store's own order changes when :meth:`System.reorder` sorts it)."""
        arrays = self.system.p.export()
        order = self._id_order(arrays["id"])
        return arrays if order is None else {k: v[order] for k, v in arrays.items()}

    @staticmethod
    def _id_order(ids):
        """The permutation that puts the store's arrays in ID order (None: already in it)."""
        if np.all(ids[1:] >= ids[:-1]):
            return None
        return np.argsort(ids, kind="stable")

    def diagnostics(self) -> dict:
        d = self.system.diagnostics()
        d["time"] = self.t
        d["step"] = self.steps
        return d

    def request_stop(self) -> None:
        """Stop at the next step boundary (after a checkpoint when there is an output folder): what SIGINT does."""
        self._stop.request()

    # ---------------------------------------------------------------- output
    def write_snapshot(self, index: int) -> Path:
        from ..io.snapshot import SNAPSHOT_NAMES, snapshot_path, write_snapshot

        arrays = self.particles()
        data = {SNAPSHOT_NAMES[k]: v for k, v in arrays.items() if k in SNAPSHOT_NAMES}
        for name in ("InternalEnergies", "Densities", "Pressures"):  # gravity-only runs: no gas state
            data.setdefault(name, np.zeros(len(arrays["m"])))
        temperatures = self.system.temperatures()
        if temperatures is not None:
            order = self._id_order(self.system.p.get("id"))
            data["Temperatures"] = temperatures if order is None else temperatures[order]
        path = snapshot_path(self.out, index)
        physics = self.system.physics
        box = physics.box[: physics.dim]
        if any(box):  # open axes of a partly periodic box: their current extent
            extent = np.ptp(arrays["x"], axis=0)
            box = tuple(b if b > 0 else max(float(e), 1e-30) for b, e in zip(box, extent))
        write_snapshot(path, {k: v for k, v in data.items() if v is not None}, time=self.t,
                       units=self.setup.units, dim=physics.dim, box_size=box if any(box) else None,
                       parameters=self.parameters, run_name=self.name,
                       code={"version": __version__, "git_revision": git_revision()})
        self.snapshots.append(path.name)
        return path

    # ------------------------------------------------------------ checkpoints
    def _wall_now(self) -> float:
        """Wall-clock seconds used by the run so far, earlier sessions included."""
        t0 = getattr(self, "_session_wall0", None)
        return self.wall_used + (time.perf_counter() - t0 if t0 is not None else 0.0)

    def _checkpoint_meta(self, t_end, n_out) -> dict:
        hyd = self.system.hydro
        return {
            "scene": self.name,
            "parameters": self.parameters,
            "t_end": t_end,
            "n_snapshots": n_out,
            "arch": self.backend.arch,
            "precision": self.backend.precision,
            "dim": self.system.dim,
            "capacity": self.system.p.capacity,
            "n": self.system.p.n,
            "step": self.steps,
            "t": self.t,
            "next_output": self.next_output,
            "integrator": self.integrator.name,
            "integrator_state": self.integrator.state(),
            "rate_evaluations": self.system.rate_evaluations,
            "n_capped": hyd.n_capped if hyd is not None else None,
            "history": self.history,
            "monitor_history": self.monitor_history,
            "snapshots": self.snapshots,
            "wall_time_s": self._wall_now(),
            "dt_min_seen": self.dt_min_seen if math.isfinite(self.dt_min_seen) else None,
            "dt_first": self.dt_first,
            "restarts": self.restarts,
            "written": now_iso(),
            "version": __version__,
        }

    def save_checkpoint(self) -> Path:
        """Write ``out/checkpoints/checkpoint_<steps>.h5`` now (call at a step boundary); keep the last two."""
        if self.out is None:
            raise ValueError("save_checkpoint needs an output folder (run(out=...))")
        t_end, n_out = self._schedule
        fields = self.system.p.read(rows=self.system.p.capacity)
        path = write_checkpoint(checkpoint_path(self.out, self.steps), fields, self._checkpoint_meta(t_end, n_out))
        self._last_ckpt_step = self.steps
        self._last_ckpt_wall = time.perf_counter()
        self.last_checkpoint = path
        self._event(f"checkpoint {path.relative_to(self.out)} (step {self.steps}, t={self.t:.6g})")
        return path

    def load_checkpoint(self, ckpt, t_end=None, n_out=None) -> None:
        """Restore the whole state from a :class:`~taichi_sph.io.checkpoint.Checkpoint`.

        Every particle field is overwritten with the stored array (same dtype and
        shape, else :class:`ResumeError`), then ``integrator.restore(state)`` and ``integrator.resume()``
        (not ``start()``: the rates are not evaluated again).
        """
        meta = ckpt.meta
        expected = {"precision": self.backend.precision, "dim": self.system.dim, "capacity": self.system.p.capacity,
                    "integrator": self.integrator.name}
        if t_end is not None:
            expected["t_end"] = t_end
        if n_out is not None:
            expected["n_snapshots"] = n_out
        check_resumable(ckpt, self.name, self.parameters, expected)
        restore_particles(self.system.p, ckpt)
        self.integrator.restore(meta["integrator_state"])
        self.integrator.resume()
        self.system.rate_evaluations = int(meta["rate_evaluations"])
        self.t = float(meta["t"])
        self.steps = int(meta["step"])
        self.next_output = int(meta["next_output"])
        self.history = list(meta["history"])
        self.monitor_history = {k: list(v) for k, v in meta["monitor_history"].items()}
        self.snapshots = list(meta["snapshots"])
        self.wall_used = float(meta["wall_time_s"])
        self.dt_min_seen = math.inf if meta.get("dt_min_seen") is None else float(meta["dt_min_seen"])
        self.dt_first = meta.get("dt_first")
        self.restarts = int(meta.get("restarts", 0)) + 1
        self._last_ckpt_step = self.steps
        self.last_checkpoint = ckpt.path

    # ------------------------------------------------------------- run folder
    def _event(self, message: str) -> None:
        if self._log is not None:
            self._log.write(message)
        else:
            self._pending.append(message)

    def _prepare_out(self, resume, overwrite, t_end, n_out, command, checkpoint_every, checkpoint_wall):
        """Lock the folder, clean temporaries, restore a checkpoint (resume), write run.json, open log.txt."""
        out = self.out
        check_out_folder(out, resume, overwrite)
        self._lock = lock_run_dir(out)
        try:
            stale = remove_temporaries(out)
            if stale:
                self._pending.append(f"removed {len(stale)} temporary file(s) of an interrupted write")
            ckpt = None
            if resume:
                ckpt, skipped = latest_checkpoint(out)
                if ckpt is None and skipped:
                    raise ResumeError(f"--resume: no valid checkpoint in {out}: " + "; ".join(
                        f"{path.name}: {reason}" for path, reason in skipped))
                for path, reason in skipped:
                    msg = f"skipping invalid checkpoint {path.name}: {reason}"
                    print(f"taichi-sph: {msg}", file=sys.stderr)
                    self._pending.append(msg)
                if ckpt is None:
                    self._pending.append("resume: no checkpoint, starting from the beginning")
                else:
                    self.load_checkpoint(ckpt, t_end, n_out)
                    for path, _ in skipped:  # invalid files of later steps: not to be chosen again
                        path.unlink(missing_ok=True)
            if ckpt is None:  # a fresh start: no checkpoint or snapshot of an earlier run may stay
                self._pending.extend(clear_earlier_run(out, n_out))
            (out / "failure.json").unlink(missing_ok=True)  # this session has not failed (yet)
            session = session_record(command, self.backend.arch, ckpt.path.name if ckpt else None, self.steps, self.t)
            write_run_json(out / "run.json", session, {
                "scene": self.name, "parameters": self.parameters, "t_end": t_end, "n_snapshots": n_out,
                "n_particles": self.system.n, "arch": self.backend.arch, "precision": self.backend.precision,
                "integrator": self.integrator.name, "checkpoint_every": checkpoint_every,
                "checkpoint_wall_s": checkpoint_wall}, resumed=ckpt is not None)
            self._log = RunLog(out / "log.txt", fresh=ckpt is None)
        except BaseException:
            self._lock.release()
            raise
        if ckpt is None:
            self._log.write(f"start {self.name}: {self.system.n} particles, t_end={t_end:.6g}, {n_out} snapshots, "
                            f"arch={self.backend.arch}, precision={self.backend.precision}, "
                            f"integrator={self.integrator.name}")
        else:
            self._log.write(f"resume from {ckpt.path.relative_to(out)}: step {self.steps}, t={self.t:.6g}, "
                            f"next snapshot {self.next_output}, wall used {fmt_duration(self.wall_used)}")
        for msg in self._pending:
            self._log.write(msg)
        self._pending = []
        return ckpt

    def _write_failure(self, exc) -> None:
        """``failure.json``: the message, where it happened, the particle and its whole state."""
        if self.out is None:
            return
        data = failure_record(
            exc, self.system.p.export, self.system.n, scene=self.name, step=self.steps, time=self.t,
            dt_next=getattr(self.integrator, "dt_next", None),
            last_snapshot=self.snapshots[-1] if self.snapshots else None,
            last_checkpoint=self.last_checkpoint.name if self.last_checkpoint else None,
            wall_time_s=self._wall_now(), failed_at=now_iso())
        write_json_atomic(self.out / "failure.json", finite_or_str(data))
        self._event(f"FAILED at step {self.steps}, t={self.t:.6g}: {exc}")
        if self.snapshots:
            self._event(f"last good snapshot kept: {self.snapshots[-1]}")

    # ------------------------------------------------------------------- run
    def run(self, out=None, t_end=None, *, checkpoint_every=None, checkpoint_wall=None, resume=False,
            overwrite=False, dt_floor=DT_FLOOR, log_every=100, log_wall=10.0, command=None,
            resume_command=None) -> dict:
        """Integrate to ``t_end`` (default: the scene's), writing outputs to ``out`` if given.

        ``checkpoint_every``: write a checkpoint every that many steps; ``checkpoint_wall``:
        every that many wall-clock seconds (both at step boundaries, both optional).
        ``resume``: continue from the newest valid checkpoint in ``out`` (none: start
        from the beginning; checkpoints that are all invalid: :class:`ResumeError`).
        ``overwrite``: start afresh in a folder that holds an earlier run (its checkpoints and
        extra snapshots are removed); without it, and without ``resume``, such a folder is
        refused (:class:`RunDirError`). ``dt_floor``: a step below this fraction of the run's
        first step (or below ``Physics.dt_min``) is a time-step collapse and stops the run
        (:class:`RunFailure` naming the limiting particle); 0 turns the relative floor off.
        ``log_every``/``log_wall``: a progress line in
        ``out/log.txt`` every that many steps or seconds. ``command``: the command
        line recorded in run.json (default ``sys.argv``); ``resume_command``: what
        the interruption message tells to run. Raises :class:`RunFailure` (after
        writing failure.json), :class:`RunInterrupted` (after a checkpoint) or
        :class:`ResumeError` (checkpoint of another run).
        """
        t_end = self.setup.t_end if t_end is None else t_end
        n_out = max(1, self.setup.n_snapshots)
        self._schedule = (t_end, n_out)
        self.out = Path(out) if out else None
        if resume and self.out is None:
            raise ValueError("resume=True needs the output folder (out=...)")
        if checkpoint_every is not None and int(checkpoint_every) < 1:
            raise ValueError(f"checkpoint_every={checkpoint_every}: must be at least 1")
        if checkpoint_wall is not None and not (0 < checkpoint_wall < math.inf):
            raise ValueError(f"checkpoint_wall={checkpoint_wall}: must be positive and finite")
        if not 0 <= dt_floor < 1:
            raise ValueError(f"dt_floor={dt_floor}: allowed range is [0, 1)")
        self._dt_floor = float(dt_floor)
        self._stop = StopSignals(checkpointing=self.out is not None)
        self._last_ckpt_step, self.last_checkpoint = -1, None  # load_checkpoint() sets them on a resume
        resumed = None
        if self.out:
            resumed = self._prepare_out(resume, overwrite, t_end, n_out, command, checkpoint_every, checkpoint_wall)
        self._session_wall0 = time.perf_counter()
        self._last_ckpt_wall = self._session_wall0
        self._log_step, self._log_wall = self.steps, self._session_wall0
        self._t_session0 = self.t
        status, failure = "completed", None
        self._stop.install()
        bar = None
        try:
            if resumed is None:
                self.dt_min_seen, self.restarts = math.inf, 0
                self.integrator.start()
                self.dt_first = getattr(self.integrator, "dt_next", None)
                self.system.check_finite()
                self._record()
                self.next_output = 1
                if self.out:
                    self.write_snapshot(0)
            bar = self._progress_bar(t_end)
            every = int(checkpoint_every) if checkpoint_every else None
            while self.next_output <= n_out:
                t_out = t_end * self.next_output / n_out
                if self.t < t_out * (1 - 1e-12):
                    dt = self._step(t_out)
                    if bar:
                        bar.update(dt)
                        if self.steps % 20 == 0:
                            bar.set_postfix(step=self.steps, dt=f"{dt:.3g}", refresh=False)
                    if self._log is not None:
                        self._log_progress(dt, t_end, log_every, log_wall)
                if self.t >= t_out * (1 - 1e-12):
                    self._output()
                if self.next_output <= n_out:
                    self._at_step_boundary(every, checkpoint_wall)
        except KeyboardInterrupt as exc:
            status, failure = "interrupted", str(exc) or "KeyboardInterrupt"
            if self.out:
                hint = resume_command or (f"Simulation.from_scene({self.name!r}, ...).run(out={str(self.out)!r}, "
                                          "resume=True)")
                self._event(f"interrupted: {failure}")
                if isinstance(exc, RunInterrupted) and exc.checkpoint:
                    self._event(f"resume with: {hint}")
            raise
        except Exception as exc:  # any error inside the run is a failed run, never a completed one
            status, failure = "failed", f"{type(exc).__name__}: {exc}"
            self._write_failure(exc)
            raise
        finally:
            self._stop.restore()
            if bar:
                bar.close()
            wall = self._wall_now()
            self.summary = run_summary(self, t_end, wall, status, failure)
            if self.out:
                write_json_atomic(self.out / "summary.json", self.summary)
                if status == "completed":
                    self._event(f"completed: {self.steps} steps, t={self.t:.6g}, wall {fmt_duration(wall)}")
                if self._log is not None:
                    self._log.close()
                    self._log = None
                self._lock.release()
            self._session_wall0 = None
            self.wall_used = wall
        return self.summary

    def _step(self, t_out: float) -> float:
        """One step of the integrator, at most to the output time ``t_out``, checked (finite, time step above
        the floor); returns its length."""
        reorder = self.system.physics.reorder_every
        if reorder and self.steps % reorder == 0:
            self.system.reorder()
        dt = self.integrator.step(t_out - self.t)
        self.t = t_out if dt >= t_out - self.t else self.t + dt
        self.steps += 1
        self.dt_min_seen = min(self.dt_min_seen, dt)
        self.system.check_finite()
        self._check_timestep()
        return dt

    def _output(self) -> None:
        """At an output time: diagnostics and monitors recorded, the snapshot written."""
        self._record()
        if self.out:
            path = self.write_snapshot(self.next_output)
            self._event(f"snapshot {path.name} at t={self.t:.6g} (step {self.steps})")
        self.next_output += 1

    def _at_step_boundary(self, every, checkpoint_wall) -> None:
        """The only place a checkpoint is taken or the run stops: on a stop request (after a checkpoint,
        :class:`RunInterrupted`), or every ``every`` steps / ``checkpoint_wall`` seconds."""
        if self._stop.received is not None:
            ckpt = None
            if self.out:
                ckpt = self.last_checkpoint if self._last_ckpt_step == self.steps else self.save_checkpoint()
            raise RunInterrupted(self._stop.received, ckpt, self.steps, self.t)
        if self.out and self.steps != self._last_ckpt_step and (
                (every and self.steps % every == 0)
                or (checkpoint_wall and time.perf_counter() - self._last_ckpt_wall >= checkpoint_wall)):
            self.save_checkpoint()

    def _log_progress(self, dt, t_end, log_every, log_wall):
        now = time.perf_counter()
        if not ((log_every and self.steps - self._log_step >= log_every)
                or (log_wall and now - self._log_wall >= log_wall)):
            return
        rate = (self.steps - self._log_step) / max(now - self._log_wall, 1e-9)
        elapsed = now - self._session_wall0
        sim_rate = (self.t - self._t_session0) / elapsed if elapsed > 0 else 0.0
        eta = (t_end - self.t) / sim_rate if sim_rate > 0 else math.inf
        pct = 100.0 * self.t / t_end if t_end else 100.0
        self._log.write(f"step {self.steps}  t={self.t:.6g}/{t_end:.6g} ({pct:.1f}%)  dt={dt:.3e}  "
                        f"steps/s={rate:.3g}  elapsed {fmt_duration(self._wall_now())}  ETA {fmt_duration(eta)}")
        self._log_step, self._log_wall = self.steps, now

    def _record(self):
        """Diagnostics and the scene's monitors at the current time."""
        self.history.append(self.diagnostics())
        if self.setup.monitors:
            particles = self.particles()
            for name, monitor in self.setup.monitors.items():
                self.monitor_history.setdefault(name, []).append({"time": self.t, **monitor(particles, self.t)})

    def _check_timestep(self):
        floor = self.system.physics.dt_min
        if self._dt_floor and self.dt_first:
            floor = max(floor, self._dt_floor * self.dt_first)
        if floor > 0 and self.integrator.dt_next < floor:
            info = self.system.limiting_particle()
            exc = RunFailure(f"time step {self.integrator.dt_next:.3e} fell below the floor dt_min={floor:.3e} "
                             f"at t={self.t:.6g}, step {self.steps}: limited by {info['criterion']} of {info}")
            exc.particle = info["particle"]
            exc.info = info
            raise exc

    def _progress_bar(self, t_end):
        if not self.progress:
            return None
        from tqdm.auto import tqdm

        return tqdm(total=t_end, initial=self.t, unit="t", desc=self.name, unit_scale=False, dynamic_ncols=True,
                    bar_format="{desc}: {percentage:3.0f}%|{bar}| t={n:.4g}/{total:.4g} [{elapsed}<{remaining}]{postfix}")
