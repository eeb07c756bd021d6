"""Stopping a run cleanly: SIGINT (Ctrl-C) and SIGTERM end it at the next step boundary.

The first signal is only recorded (:class:`StopSignals`); the run loop checks it at each step
boundary, writes a checkpoint and raises :class:`RunInterrupted`. The same signal again aborts at once
(``KeyboardInterrupt``: Ctrl-C twice); the other one does not, so a sweep worker's SIGINT and the
SIGTERM a run gets when that worker dies (:mod:`taichi_sph.sweep`) still stop it at a checkpoint.
Handlers are installed only in the main thread (Python allows no other).
"""
import signal
import sys
import threading

__all__ = ["RunInterrupted", "StopSignals"]


class RunInterrupted(KeyboardInterrupt):
    """The run stopped at a step boundary on SIGINT/SIGTERM (or :meth:`Simulation.request_stop`).

    ``checkpoint``: the checkpoint written at that boundary (None without an output folder);
    ``signum``: the signal; ``step``, ``t``: where the run stopped.
    """

    def __init__(self, signum, checkpoint, step, t):
        self.signum = signum
        self.checkpoint = checkpoint
        self.step = step
        self.t = t
        name = signal.Signals(signum).name if signum else "request"
        where = f"checkpoint {checkpoint}" if checkpoint else "no checkpoint (no output folder)"
        super().__init__(f"interrupted by {name} at step {step}, t={t:.6g}; {where}")


class StopSignals:
    """The stop request of one run: ``received`` is the first signal's number (None: none yet).

    :meth:`install` sets the handlers, :meth:`restore` puts the previous ones back; :meth:`request`
    asks for a stop without a signal (SIGINT's number is recorded).
    ``checkpointing``: the message tells that a checkpoint will be written first.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, checkpointing: bool = False):
        self.checkpointing = checkpointing
        self.received = None
        self._old = {}

    def request(self) -> None:
        self.received = signal.SIGINT

    def _on_signal(self, signum, frame):
        if self.received is not None:
            if signum == self.received:
                raise KeyboardInterrupt  # the same signal again: stop now
            return  # already stopping at the next step boundary
        self.received = signum
        what = " after writing a checkpoint" if self.checkpointing else ""
        print(f"\ntaichi-sph: {signal.Signals(signum).name}: stopping at the next step boundary{what} "
              "(send it again to abort at once)", file=sys.stderr, flush=True)

    def install(self) -> None:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                try:
                    self._old[sig] = signal.signal(sig, self._on_signal)
                except (ValueError, OSError):
                    pass

    def restore(self) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        self._old = {}
