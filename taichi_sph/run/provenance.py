"""Where a run came from: code version, git revision, package versions, the machine (for run.json)."""
import functools
import os
import platform
import subprocess
from pathlib import Path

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
