"""Writing files so that nobody ever sees a half-written one.

:func:`atomic_path` yields a hidden temporary name in the target's folder; when
the block succeeds the file is fsynced, renamed onto the target (``os.replace``
is atomic on POSIX) and the folder fsynced; when it fails the temporary is removed.
"""
import contextlib
import json
import os
import uuid
from pathlib import Path

import numpy as np


def fsync_dir(folder) -> None:
    """Make a rename in ``folder`` durable (not possible on every file system)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path):
    """``with atomic_path(p) as tmp: write(tmp)`` -- ``p`` appears complete or not at all."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def write_json_atomic(path: Path, data) -> None:
    """Write JSON via a temporary file in the same folder, renamed into place."""
    with atomic_path(path) as tmp:
        with open(tmp, "w") as f:
            json.dump(data, f, indent=2, default=json_default)

def json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def normalise(obj):
    """``obj`` as it reads back from JSON (tuples -> lists, numpy -> Python)."""
    return json.loads(json.dumps(obj, default=json_default))
