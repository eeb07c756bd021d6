"""The run's plain-text log (log.txt) and the time formats it uses."""
import datetime
import logging
import math
from pathlib import Path


def now_iso() -> str:
    return datetime.datetime.now().astimezone().isoformat(timespec="seconds")


def fmt_duration(seconds: float) -> str:
    if not math.isfinite(seconds) or seconds < 0:
        return "?"
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


class RunLog(logging.Handler):
    """``log.txt``: one time-stamped line per progress report or event, flushed as written.

    While open it also takes the package's INFO messages (logger ``taichi_sph``: e.g. each switch
    of the ``auto`` integrator)."""

    def __init__(self, path: Path, fresh: bool):
        super().__init__(level=logging.INFO)
        self.path = Path(path)
        self.f = open(self.path, "w" if fresh else "a", buffering=1, encoding="utf-8")
        package = logging.getLogger("taichi_sph")
        self._package_level = package.level  # restored by close(): the run's log changes nothing after it
        if package.getEffectiveLevel() > logging.INFO:
            package.setLevel(logging.INFO)
        package.addHandler(self)

    def emit(self, record: logging.LogRecord) -> None:
        self.write(record.getMessage())

    def write(self, message: str) -> None:
        if self.f is None:
            return
        stamp = datetime.datetime.now().strftime("%Y-%m-%d %H:%M:%S")
        for line in str(message).splitlines() or [""]:
            self.f.write(f"{stamp}  {line}\n")
        self.f.flush()

    def close(self) -> None:
        package = logging.getLogger("taichi_sph")
        package.removeHandler(self)
        package.setLevel(self._package_level)
        if self.f is not None:
            self.f.close()
            self.f = None
        super().close()
