"""Checkpoints: the whole state of a run, so that a restart loses nothing.

A checkpoint is one HDF5 file ``DIR/checkpoints/checkpoint_NNNNNN.h5`` (NNNNNN =
the step count) holding

* ``particles/<name>``: every allocated particle field (``System.p.fields``) as
  its full numpy array (all ``capacity`` rows, the field's exact dtype);
* ``arrays/<k>``: numpy arrays found in the integrator's ``state()`` dict (the
  JSON below refers to them as ``{"__ndarray__": "arrays/<k>"}``);
* ``meta.json``: a uint8 dataset with UTF-8 JSON: particle count, step count,
  time, the output schedule position, the integrator's ``state()``, the
  diagnostics and monitor histories, the snapshot list, the rate-evaluation
  counter, the wall time used so far, the scene and its resolved parameters;
* root attributes ``format`` (``taichi-sph-checkpoint``), ``format_version``,
  ``step``, ``sha256`` (over every dataset's path, dtype, shape and bytes, in
  sorted order) and, written last, ``complete = 1``.

Files are written under a temporary name in the same folder
(``.checkpoint_NNNNNN.h5.<pid>.<rand>.tmp``), fsynced, renamed into place with
``os.replace`` and the folder is fsynced: a reader sees the old set of
checkpoints or the new one, never a partial file under a checkpoint name. A file
that does not open, lacks ``complete`` or fails its checksum is invalid;
:func:`latest_checkpoint` skips it in favour of the next older one. After a new
checkpoint is in place, all but the newest ``keep`` (2) are deleted.

:func:`check_resumable` and :func:`restore_particles` check that a checkpoint belongs to the run
that loads it and put its particle fields back (:class:`ResumeError` otherwise).

The run directory's other bookkeeping (the lock, stale temporaries) is here too.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from .atomic import atomic_path, fsync_dir, normalise

__all__ = [
    "Checkpoint",
    "CheckpointError",
    "ResumeError",
    "check_resumable",
    "restore_particles",
    "RunDirLocked",
    "checkpoint_dir",
    "checkpoint_path",
    "latest_checkpoint",
    "list_checkpoints",
    "lock_run_dir",
    "prune_checkpoints",
    "read_checkpoint",
    "remove_temporaries",
    "write_checkpoint",
    "finite_or_str",
]

FORMAT = "taichi-sph-checkpoint"
FORMAT_VERSION = 1
KEEP = 2
_NAME_RE = re.compile(r"^checkpoint_(\d{6,})\.h5$")


class CheckpointError(ValueError):
    """A checkpoint file is missing, truncated, corrupt or not a checkpoint."""


class ResumeError(ValueError):
    """A checkpoint does not belong to this run (scene, parameters, precision, particle layout),
    or a resume found checkpoints but none of them valid."""


class RunDirLocked(RuntimeError):
    """Another process holds the run directory's lock."""


@dataclass
class Checkpoint:
    path: Path
    step: int
    particles: dict[str, np.ndarray]
    meta: dict


# ----------------------------------------------------------------------------- names


def checkpoint_dir(out_dir) -> Path:
    return Path(out_dir) / "checkpoints"


def checkpoint_path(out_dir, step: int) -> Path:
    return checkpoint_dir(out_dir) / f"checkpoint_{int(step):06d}.h5"


def list_checkpoints(out_dir) -> list[Path]:
    """Checkpoint files of a run directory, oldest (lowest step) first; temporaries excluded."""
    return _list_in(checkpoint_dir(out_dir))


def _list_in(d: Path) -> list[Path]:
    d = Path(d)
    if not d.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in d.iterdir() if (m := _NAME_RE.match(p.name)) and p.is_file()]
    return [p for _, p in sorted(found)]


def _step_of(path: Path) -> int:
    m = _NAME_RE.match(Path(path).name)
    return int(m.group(1)) if m else -1


# ----------------------------------------------------------------------------- encoding


def _encode(obj, arrays: dict, where: str):
    """JSON-able copy of ``obj`` with numpy arrays/scalars (and Taichi fields) moved to ``arrays``."""
    if isinstance(obj, np.ndarray) or isinstance(obj, np.generic) or (
            hasattr(obj, "to_numpy") and hasattr(obj, "shape")):
        a = obj.to_numpy() if hasattr(obj, "to_numpy") and not isinstance(obj, (np.ndarray, np.generic)) else obj
        key = f"arrays/{len(arrays)}"
        arrays[key] = np.asarray(a)
        return {"__ndarray__": key, "scalar": bool(isinstance(obj, np.generic))}
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise TypeError(f"checkpoint: key {k!r} at {where} is not a string")
            out[k] = _encode(v, arrays, f"{where}.{k}")
        return out
    if isinstance(obj, (list, tuple)):
        return [_encode(v, arrays, f"{where}[{i}]") for i, v in enumerate(obj)]
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise TypeError(f"checkpoint: cannot store a {type(obj).__name__} at {where}")


def _decode(obj, arrays: dict):
    if isinstance(obj, dict):
        if "__ndarray__" in obj and set(obj) <= {"__ndarray__", "scalar"}:
            a = arrays[obj["__ndarray__"]]
            return a[()] if obj.get("scalar") else a
        return {k: _decode(v, arrays) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v, arrays) for v in obj]
    return obj


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"checkpoint: cannot store a {type(obj).__name__} in JSON")


def _digest(datasets: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(datasets):
        a = np.ascontiguousarray(datasets[name])
        h.update(name.encode())
        h.update(b"\0" + a.dtype.str.encode() + b"\0" + repr(a.shape).encode() + b"\0")
        h.update(a.reshape(-1).view(np.uint8))
    return h.hexdigest()


def write_checkpoint(path, particles: dict[str, np.ndarray], meta: dict, *, keep: int | None = KEEP) -> Path:
    """Write a checkpoint atomically; then delete all but the newest ``keep`` in its folder.

    ``particles``: field name -> full numpy array; ``meta``: JSON-able dict whose
    ``integrator_state`` entry (if any) may hold numpy arrays. ``meta["step"]``
    is the step count.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {}
    meta = dict(meta)
    if "integrator_state" in meta:
        meta["integrator_state"] = _encode(meta["integrator_state"], arrays, "integrator_state")
    text = json.dumps(meta, default=_json_default, allow_nan=True).encode("utf-8")
    datasets = {f"particles/{k}": np.asarray(v) for k, v in particles.items()}
    datasets.update(arrays)
    datasets["meta.json"] = np.frombuffer(text, dtype=np.uint8)
    digest = _digest(datasets)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "x") as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["step"] = int(meta.get("step", _step_of(path)))
            for name, a in datasets.items():
                f.create_dataset(name, data=a)
            f.attrs["sha256"] = digest
            f.flush()
            f.attrs["complete"] = 1  # the completeness marker, last
    if keep:
        _prune_folder(path.parent, keep, newest=path)
    return path


def read_checkpoint(path) -> Checkpoint:
    """Read and verify a checkpoint; :class:`CheckpointError` if it is truncated, corrupt or incomplete."""
    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise CheckpointError(f"{path}: not a taichi-sph checkpoint")
            if int(f.attrs.get("complete", 0)) != 1:
                raise CheckpointError(f"{path}: incomplete (no completeness marker)")
            version = int(f.attrs.get("format_version", 0))
            if version > FORMAT_VERSION:
                raise CheckpointError(f"{path}: format version {version} is newer than this code's {FORMAT_VERSION}")
            datasets: dict[str, np.ndarray] = {}

            def visit(name, obj):
                if isinstance(obj, h5py.Dataset):
                    datasets[name] = obj[()]

            f.visititems(visit)
            digest = f.attrs.get("sha256")
            step = int(f.attrs.get("step", _step_of(path)))
    except CheckpointError:
        raise
    except Exception as exc:  # truncated or garbled HDF5: h5py raises OSError/KeyError/ValueError...
        raise CheckpointError(f"{path}: unreadable ({type(exc).__name__}: {exc})") from None
    if isinstance(digest, bytes):
        digest = digest.decode()
    if digest != _digest(datasets):
        raise CheckpointError(f"{path}: checksum mismatch (corrupt file)")
    if "meta.json" not in datasets:
        raise CheckpointError(f"{path}: no meta.json")
    try:
        meta = json.loads(datasets.pop("meta.json").tobytes().decode("utf-8"))
    except ValueError as exc:
        raise CheckpointError(f"{path}: bad meta.json ({exc})") from None
    arrays = {k: v for k, v in datasets.items() if k.startswith("arrays/")}
    if "integrator_state" in meta:
        meta["integrator_state"] = _decode(meta["integrator_state"], arrays)
    particles = {k[len("particles/"):]: v for k, v in datasets.items() if k.startswith("particles/")}
    return Checkpoint(path=path, step=step, particles=particles, meta=meta)


def latest_checkpoint(out_dir) -> tuple[Checkpoint | None, list[tuple[Path, str]]]:
    """The newest valid checkpoint of a run directory (None if there is none) and the (path, reason) skipped."""
    skipped = []
    for path in reversed(list_checkpoints(out_dir)):
        try:
            return read_checkpoint(path), skipped
        except CheckpointError as exc:
            skipped.append((path, str(exc)))
    return None, skipped


def prune_checkpoints(out_dir, keep: int = KEEP) -> list[Path]:
    """Delete all but the ``keep`` newest checkpoints of a run directory (by step). Returns those deleted."""
    return _prune_folder(checkpoint_dir(out_dir), keep)


def _prune_folder(folder: Path, keep: int, newest: Path | None = None) -> list[Path]:
    paths = _list_in(folder)
    if newest is not None:
        paths = [p for p in paths if _step_of(p) <= _step_of(newest)]  # never delete the files of a later step here
    doomed = paths[:-keep] if keep > 0 else paths
    removed = []
    for p in doomed:
        if newest is not None and p.name == Path(newest).name:
            continue
        try:
            p.unlink()
            removed.append(p)
        except FileNotFoundError:
            pass
    if removed:
        fsync_dir(Path(folder))
    return removed


def remove_temporaries(out_dir) -> list[Path]:
    """Delete temporaries a killed process left in a run directory (snapshots, checkpoints, JSON files)."""
    out_dir = Path(out_dir)
    removed = []
    patterns = [(out_dir, ".snapshot_*.tmp"), (out_dir, "*.json.*.tmp"), (checkpoint_dir(out_dir), ".checkpoint_*.tmp")]
    for d, pattern in patterns:
        if d.is_dir():
            for p in d.glob(pattern):
                try:
                    p.unlink()
                    removed.append(p)
                except OSError:
                    pass
    return removed


# ----------------------------------------------------------------------------- lock


class _Lock:
    def __init__(self, fd):
        self.fd = fd

    def release(self):
        if self.fd is not None:
            os.close(self.fd)  # closing drops the flock
            self.fd = None


def lock_run_dir(out_dir) -> _Lock:
    """Take ``DIR/.lock`` (an flock, freed by the OS when the process dies, SIGKILL included).

    Raises :class:`RunDirLocked` if another live process holds it.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fd = os.open(out_dir / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        return _Lock(fd)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        raise RunDirLocked(f"{out_dir} is in use by another taichi-sph run (lock {out_dir / '.lock'})") from None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    return _Lock(fd)


def finite_or_str(obj):
    """A copy with non-finite floats as the strings 'nan', 'inf', '-inf' (strict JSON for failure.json)."""
    if isinstance(obj, dict):
        return {k: finite_or_str(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_str(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return finite_or_str(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return "nan" if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    return obj


def check_resumable(ckpt: Checkpoint, scene: str, parameters: dict, expected: dict) -> None:
    """Raise :class:`ResumeError` unless ``ckpt`` was written by a run of ``scene`` with these
    ``parameters`` (JSON-normalised) and the ``expected`` meta values (precision, dim, ...)."""
    meta = ckpt.meta
    where = f"checkpoint {ckpt.path}"
    if meta.get("scene") != scene:
        raise ResumeError(f"{where} is of scene {meta.get('scene')!r}, not {scene!r}")
    mine, theirs = normalise(parameters), meta.get("parameters", {})
    if mine != theirs:
        diff = [f"{k}={mine.get(k)!r} here, {theirs.get(k)!r} there"
                for k in sorted(set(mine) | set(theirs)) if mine.get(k) != theirs.get(k)]
        raise ResumeError(f"{where} was written with other parameters: {'; '.join(diff)}")
    for key, value in expected.items():
        if meta.get(key) != value:
            raise ResumeError(f"{where}: {key} is {meta.get(key)!r} there, {value!r} here")


def restore_particles(store, ckpt: Checkpoint) -> None:
    """Overwrite every field of the particle store with the checkpoint's arrays (allocating the fields
    the earlier session had allocated later); every field is checked (same dtype and shape, none
    missing) before anything changes, else :class:`ResumeError`."""
    from ..particles import FIELD_SPECS

    where = f"checkpoint {ckpt.path}"
    missing = set(store.fields) - set(ckpt.particles)
    if missing:
        raise ResumeError(f"{where} lacks the particle fields {', '.join(sorted(missing))}")
    for name, values in ckpt.particles.items():
        if name not in store.fields:  # allocated later in the earlier session (e.g. T, a_scratch)
            if name in FIELD_SPECS:
                store.require(name)
            else:
                like = "x" if values.ndim == 2 else ("id" if values.dtype.kind in "iu" else "m")
                store.require(name, like=like)
        shape, dtype = store.layout(name)
        if shape != values.shape or dtype != values.dtype:
            raise ResumeError(f"{where}: field {name!r} is {values.dtype}{values.shape} there, "
                              f"{dtype}{shape} here")
    store.write(ckpt.particles, store.capacity)
    store.n = int(ckpt.meta["n"])
