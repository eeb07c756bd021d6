"""``failure.json``: what a failed run leaves behind, naming the particle that went wrong first.

The particle is the one the exception names (``exc.particle``, or "particle N" in its message),
else the first one with a non-finite value in any field; its whole state is recorded (store
order: failures name store indices).
"""
import re
import traceback

import numpy as np

__all__ = ["failed_particle", "failure_record"]


def failed_particle(exc, arrays: dict, n: int):
    """The store index of the particle the failure is about, or None."""
    i = getattr(exc, "particle", None)
    if i is None:
        named = re.search(r"particle (\d+)", str(exc))
        i = int(named.group(1)) if named else None
    if i is None:
        bad = np.zeros(n, dtype=bool)
        for a in arrays.values():
            if a.dtype.kind == "f":
                bad |= ~np.isfinite(a[:n].reshape(n, -1)).all(axis=1)
        i = int(np.argmax(bad)) if bad.any() else None
    return i


def failure_record(exc, read_particles, n: int, **where) -> dict:
    """The failure.json record of ``exc``: status, error, message, the last traceback lines, the
    caller's ``where`` (step, time, last snapshot, ...), the particle and its state.
    ``read_particles()`` returns the store's arrays; if it fails (the device may be unusable after
    the failure) the reason is recorded instead."""
    data = {"status": "failed", "error": type(exc).__name__, "message": str(exc), **where,
            "traceback": traceback.format_exception(exc)[-6:]}
    try:
        arrays = read_particles()
        i = failed_particle(exc, arrays, n)
        data["particle"] = i
        if i is not None and 0 <= i < n:
            data["state"] = {k: v[i].tolist() for k, v in arrays.items()}
    except Exception as read_exc:
        data["state_error"] = f"{type(read_exc).__name__}: {read_exc}"
    if getattr(exc, "info", None):
        data["info"] = exc.info
    return data
