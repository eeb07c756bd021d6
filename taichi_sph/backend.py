"""One Taichi runtime per process: architecture and floating-point precision.

Taichi fields cannot outlive a second ``ti.init`` (touching one segfaults), so the
whole package goes through :func:`init`, which initialises once and refuses a
conflicting second request instead of silently re-initialising.

Compiled kernels are cached on disk (:func:`cache_dir`, up to ``CACHE_BYTES``); the runtime starts
and ends under an flock on the cache (:func:`_cache_guard`), and a lock that a killed process left
on it is cleared first (:func:`remove_stale_cache_lock`). On the CPU,
Taichi's own IR optimisations (``advanced_optimization``) are off: LLVM's optimiser does the
work that matters there, the kernels run as fast either way, and compiling takes about half
as long (measurements in docs/architecture.md, "Compile time").
"""
from __future__ import annotations

import atexit
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import taichi as ti

ARCHES = ("cpu", "cuda", "auto")


class BackendUnavailable(ValueError):
    """The requested architecture is not available on this machine."""

PRECISIONS = ("f64", "f32")


@dataclass(frozen=True)
class Backend:
    arch: str
    precision: str

    @property
    def real(self):
        """The Taichi float type of every particle field."""
        return ti.f64 if self.precision == "f64" else ti.f32

    @property
    def numpy_real(self):
        import numpy as np

        return np.float64 if self.precision == "f64" else np.float32


_current: Backend | None = None
CACHE_BYTES = 1 << 30  # the kernel cache's size limit (Taichi's default, 100 MB, is less than the test suite compiles)


def cache_dir() -> Path:
    """Where compiled kernels are cached (``TAICHI_SPH_CACHE`` or ``~/.cache/taichi-sph``)."""
    return Path(os.environ.get("TAICHI_SPH_CACHE", Path.home() / ".cache" / "taichi-sph"))


STALE_LOCK_S = 2.0  # Taichi holds its cache lock for 20-50 ms (measured with strace) and waits 0.2 s for it


@contextmanager
def _cache_guard(cache: Path):
    """Hold an flock on ``cache/ticache.lock.guard`` (freed by the OS when its holder dies).

    Taichi guards the cache's metadata with an ``O_EXCL`` lock file, taken while the metadata is
    read at ``ti.init`` and written when the runtime ends, and gives up after 0.2 s (a warning on
    stderr, the cache unused); taichi-sph processes take this flock around both, so they never
    contend for Taichi's lock."""
    fd = os.open(cache / "ticache.lock.guard", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_EX)
        except ImportError:  # not POSIX: no guard
            pass
        yield
    finally:
        os.close(fd)


def remove_stale_cache_lock(cache: Path) -> None:
    """Remove ``cache/ticache.lock`` once it is ``STALE_LOCK_S`` old: its holder died (SIGKILL, out of
    memory) while Taichi held it, and Taichi never clears it (every later process would warn and
    compile everything again). A younger lock is waited for: its holder is alive and quick. Called
    under :func:`_cache_guard`, so that two starting processes do not remove each other's fresh lock."""
    lock = cache / "ticache.lock"
    while True:
        try:
            age = time.time() - lock.stat().st_mtime
        except FileNotFoundError:
            return
        if not -STALE_LOCK_S < age < STALE_LOCK_S:  # stale, or dated in the future by a clock change
            lock.unlink(missing_ok=True)
            return
        time.sleep(0.05)


def _end_runtime(cache: Path) -> None:
    """At exit: end the Taichi runtime, which writes the kernel cache's metadata, under the guard."""
    with _cache_guard(cache):
        ti.reset()


def init(arch: str | None = None, precision: str | None = None) -> Backend:
    """Initialise Taichi once. ``arch`` in cpu|cuda|auto, ``precision`` in f64|f32.

    Defaults come from ``TAICHI_SPH_ARCH`` / ``TAICHI_SPH_PRECISION`` or cpu/f64.
    A later call with ``None`` arguments returns the running backend.
    """
    global _current
    arch = arch or (None if _current else os.environ.get("TAICHI_SPH_ARCH", "cpu"))
    precision = precision or (None if _current else os.environ.get("TAICHI_SPH_PRECISION", "f64"))
    if _current is not None:
        wanted = Backend(arch or _current.arch, precision or _current.precision)
        if wanted != _current and not (wanted.arch == "auto" and wanted.precision == _current.precision):
            raise RuntimeError(
                f"Taichi is already running as {_current}; a process can hold one backend only "
                f"(asked for {wanted})"
            )
        return _current
    if arch not in ARCHES:
        raise ValueError(f"arch={arch!r}: allowed values are {', '.join(ARCHES)}")
    if precision not in PRECISIONS:
        raise ValueError(f"precision={precision!r}: allowed values are {', '.join(PRECISIONS)}")
    if arch == "cuda" and not _cuda_driver_present():
        raise BackendUnavailable("--arch cuda: no CUDA driver (libcuda) on this machine; use --arch auto to fall "
                                 "back to the CPU")
    ti_arch = {"cpu": ti.cpu, "cuda": ti.cuda, "auto": ti.gpu}[arch]
    real = ti.f64 if precision == "f64" else ti.f32
    cache = cache_dir() / "kernels"
    cache.mkdir(parents=True, exist_ok=True)
    with _cache_guard(cache):
        remove_stale_cache_lock(cache)
        ti.init(
            arch=ti_arch,
            default_fp=real,
            default_ip=ti.i32,
            offline_cache=True,
            offline_cache_file_path=str(cache),
            offline_cache_max_size_of_files=CACHE_BYTES,
            advanced_optimization=arch != "cpu",
            log_level=ti.WARN,
            random_seed=0,
        )
    atexit.register(_end_runtime, cache)
    actual = "cuda" if ti.lang.impl.current_cfg().arch == ti.cuda else "cpu"
    if arch == "cuda" and actual != "cuda":  # Taichi falls back to the CPU silently
        raise BackendUnavailable("--arch cuda: no usable CUDA device here (use --arch auto to fall back to the CPU)")
    _current = Backend(actual, precision)
    return _current


def _cuda_driver_present() -> bool:
    import ctypes.util

    return ctypes.util.find_library("cuda") is not None


def current() -> Backend:
    """The running backend, initialising the default one if needed."""
    return _current or init()
