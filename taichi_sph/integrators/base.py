"""The integrator interface.

An integrator advances a :class:`~taichi_sph.system.System` by one global step:
``start()`` once (evaluates the rates at t0), then ``step(dt_max)`` repeatedly,
returning the step actually taken (never more than ``dt_max``, so output times
are hit exactly). It keeps its own counters, reported in ``summary.json``:
accepted and rejected steps, force (rate) evaluations.
"""


class Integrator:
    name = "integrator"
    order = 0

    def __init__(self, system):
        self.system = system
        self.accepted = 0
        self.rejected = 0
        self.dt_next = None

    def start(self) -> None:
        self.system.rates(potential=True)  # the first output's
        self.dt_next = self.system.timestep()

    def step(self, dt_max: float) -> float:  # pragma: no cover - interface
        raise NotImplementedError

    def counters(self) -> dict:
        return {
            "integrator": self.name,
            "accepted_steps": self.accepted,
            "rejected_steps": self.rejected,
            "force_evaluations": self.system.rate_evaluations,
        }

    def state(self) -> dict:
        """What a checkpoint must keep besides the particles."""
        return {"dt_next": self.dt_next, "accepted": self.accepted, "rejected": self.rejected}

    def restore(self, state: dict) -> None:
        self.dt_next = state["dt_next"]
        self.accepted = state["accepted"]
        self.rejected = state["rejected"]

    def resume(self) -> None:
        """After :meth:`restore` and the particles' restore, in place of :meth:`start`: derive what
        ``start`` would, from the restored fields only, and never evaluate the rates again (they are
        particle fields, and a new density solve from the converged h differs in the last bits, so the
        run would not resume bit-identically). Here nothing: ``dt_next`` is in :meth:`state`."""
