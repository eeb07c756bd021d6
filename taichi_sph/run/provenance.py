"""Where a run came from: code version, git revision, package versions, the machine; run.json."""
import functools
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

from ..io.atomic import write_json_atomic
from .log import now_iso

__version__ = "0.1.0"


@functools.lru_cache(maxsize=1)
def git_revision() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, timeout=5).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def versions() -> dict:
    from importlib import metadata

    out = {"taichi_sph": __version__, "python": platform.python_version()}
    for pkg in ("taichi", "numpy", "h5py"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def device_info(arch: str) -> dict:
    info = {"arch": arch, "machine": platform.machine(), "platform": platform.platform(),
            "hostname": platform.node(), "cpu_count": os.cpu_count()}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        info["cpu"] = platform.processor() or None
    if arch == "cuda":
        try:
            q = subprocess.run(["nvidia-smi", "--query-gpu=name,memory.total,driver_version", "--format=csv,noheader"],
                               capture_output=True, text=True, timeout=10)
            info["gpu"] = [ln.strip() for ln in q.stdout.splitlines() if ln.strip()] or None
        except (OSError, subprocess.SubprocessError):
            info["gpu"] = None
    return info


def session_record(command, arch: str, resumed_from, step: int, t: float) -> dict:
    """One entry of run.json's ``sessions``: a start or a resume of the run."""
    return {"start_time": now_iso(), "command": command if command is not None else list(sys.argv),
            "pid": os.getpid(), "arch": arch, "hostname": platform.node(),
            "resumed_from": resumed_from, "step": step, "t": t}


def write_run_json(path: Path, session: dict, run: dict, resumed: bool) -> None:
    """Add ``session`` to run.json at ``path``: to the record there when the run is resumed (and it
    reads), else to a new record made of ``run`` (scene, parameters, schedule, ...) and where the
    run came from (command, folder, device, versions, git revision). Written atomically."""
    data = None
    if resumed and path.is_file():
        try:
            data = json.loads(path.read_text())
        except ValueError:
            data = None
    if data is None:
        data = {**run, "command": session["command"], "cwd": os.getcwd(), "start_time": session["start_time"],
                "device": device_info(run["arch"]), "versions": versions(), "git_revision": git_revision(),
                "sessions": []}
    data.setdefault("sessions", []).append(session)
    write_json_atomic(path, data)
