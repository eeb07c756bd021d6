"""Benz's (1986) integrator switch: RKF1(2) when it is cheaper, the predictor-corrector otherwise.

Benz (1986, "Practical considerations b)"): "our code switches between the
Runge-Kutta-Fehlberg integrator and a first order predictor-corrector scheme
whatever is more efficient." Here the two are :class:`~.rkf.RKF12` (adaptive,
error-controlled, step also capped by the Courant/acceleration limit) and
:class:`~.predictor_corrector.PredictorCorrector` (Heun, step = the Courant limit,
no error control), and "efficient" is measured as force evaluations per unit
simulated time:

    cost_rkf = e_rkf / min(h_tol, h_C)      cost_pc = 2 / h_C

* h_C: system.timestep() at the current state (Courant and acceleration limits,
  Physics.dt_max) -- the step pc takes;
* h_tol: rkf12's tolerance step -- its controller's current proposal while rkf12
  runs; while pc runs, the step an RKF1(2) controller would propose from the error
  norm of the pc steps themselves, (h/512)|f(y_{n+1}) - f(y_n)| (the RKF1(2)
  estimate evaluated on the pc step), taking the smallest over the last
  ``WINDOW`` steps;
* e_rkf: force evaluations per accepted rkf12 step over its last ``WINDOW`` steps
  (2, plus 2 per rejected attempt); taken as 2 while pc runs.

Both schemes cost two evaluations per step, so pc is cheaper exactly when rkf12
is accuracy-limited below the Courant step (h_tol < h_C). Switch to pc when
cost_rkf > (1 + MARGIN) cost_pc; switch back to rkf12 when cost_rkf <= cost_pc
(ties go to rkf12, which controls the error at the same cost). Each mode runs at
least ``WINDOW`` steps before a switch is considered. Caveat: in pc mode the
error is *not* held to rtol -- that is the trade the seed's scheme makes.

Every switch is logged (logger ``taichi_sph.integrators``, level INFO) and kept
in ``switch_log`` (time, step, from, to, reason, costs), reported by counters().
"""
import logging
import math
from collections import deque

from .base import Integrator
from .predictor_corrector import PredictorCorrector
from .rkf import GROW_MAX, SAFETY, RKF12

log = logging.getLogger("taichi_sph.integrators")

WINDOW = 4  # steps averaged for the cost estimates, and the shortest stay in a mode
MARGIN = 0.25  # hysteresis on the switch to pc


class Auto(Integrator):
    """RKF1(2) (Fehlberg 1969, NASA TR R-315) switching to an Euler/trapezoidal predictor-corrector
    when that costs fewer force evaluations per unit time, after Benz (1986).

    Order: 1 while rkf12 runs (it propagates its first-order solution), 2 while pc runs.
    """

    name = "auto"
    order = 1

    def __init__(self, system):
        super().__init__(system)
        self.rkf = RKF12(system)
        self.pc = PredictorCorrector(system)
        self.pc.estimate_error = True
        self.mode = "rkf12"
        self.time = 0.0
        self.steps_in_mode = 0
        self.rkf_evals = deque(maxlen=WINDOW)
        self.pc_h_tol = deque(maxlen=WINDOW)
        self.switch_log: list[dict] = []
        self.steps = {"rkf12": 0, "pc": 0}
        self.evaluations = {"rkf12": 0, "pc": 0}
        self._restored = False

    @property
    def active(self):
        return self.rkf if self.mode == "rkf12" else self.pc

    def start(self) -> None:
        self.system.rates()
        if not self._restored:  # a restored state keeps its step proposal
            self.rkf.h_prop = None
        self.resume()

    def step(self, dt_max: float) -> float:
        sub = self.active
        e0 = self.system.rate_evaluations
        dt = sub.step(dt_max)
        evals = self.system.rate_evaluations - e0
        self.time += dt
        self.steps[self.mode] += 1
        self.evaluations[self.mode] += evals
        self.steps_in_mode += 1
        hc = sub._h_courant
        other = self.pc if sub is self.rkf else self.rkf
        other._h_courant = hc
        cost_pc = 2.0 / hc
        if self.mode == "rkf12":
            self.rkf_evals.append(evals)
            e_rkf = sum(self.rkf_evals) / len(self.rkf_evals)
            h_tol = self.rkf.h_prop
            cost_rkf = e_rkf / min(h_tol, hc)
            if self.steps_in_mode >= WINDOW and cost_rkf > (1.0 + MARGIN) * cost_pc:
                self._switch("pc", f"rkf12 dearer than pc: tolerance step {h_tol:.4g} vs Courant step {hc:.4g}, "
                                   f"{e_rkf:.3g} evaluations per rkf12 step", cost_rkf, cost_pc)
        else:
            self.pc_h_tol.append(self._pc_tolerance_step())
            h_tol = min(self.pc_h_tol)
            cost_rkf = 2.0 / min(h_tol, hc)
            if self.steps_in_mode >= WINDOW and cost_rkf <= cost_pc:
                self.rkf.h_prop = h_tol
                self._switch("rkf12", f"rkf12 tolerance step {h_tol:.4g} >= Courant step {hc:.4g}: "
                                      "same cost, with error control", cost_rkf, cost_pc)
        self.dt_next = self.active._dt_limit()
        self._sync_counts()
        return dt

    def _sync_counts(self) -> None:
        """Keep the base-class counters (accepted, rejected) as the totals of the two schemes."""
        self.accepted = self.rkf.accepted + self.pc.accepted
        self.rejected = self.rkf.rejected + self.pc.rejected

    def _pc_tolerance_step(self) -> float:
        """The step an RKF1(2) controller would propose after the pc step just taken."""
        err, dt = self.pc.last_err, self.pc.last_dt
        if not math.isfinite(err):
            return 0.2 * dt
        if err <= 0.0:
            return GROW_MAX * dt
        return min(dt * SAFETY * err ** -0.5, GROW_MAX * dt)

    def _switch(self, to: str, reason: str, cost_rkf: float, cost_pc: float) -> None:
        entry = {"t": self.time, "step": self.accepted_steps, "from": self.mode, "to": to, "reason": reason,
                 "cost_rkf12": cost_rkf, "cost_pc": cost_pc}
        self.switch_log.append(entry)
        log.info("auto: %s -> %s at t=%.6g (step %d): %s; cost per unit time rkf12 %.4g, pc %.4g",
                 self.mode, to, self.time, entry["step"], reason, cost_rkf, cost_pc)
        self.mode = to
        self.steps_in_mode = 0
        self.rkf_evals.clear()
        self.pc_h_tol.clear()

    # ------------------------------------------------------------ reports
    @property
    def accepted_steps(self) -> int:
        return self.rkf.accepted + self.pc.accepted

    def counters(self) -> dict:
        return {
            "integrator": self.name,
            "accepted_steps": self.accepted_steps,
            "rejected_steps": self.rkf.rejected,
            "force_evaluations": self.system.rate_evaluations,
            "mode": self.mode,
            "switches": len(self.switch_log),
            "switch_log": list(self.switch_log),
            "steps_rkf12": self.steps["rkf12"],
            "steps_pc": self.steps["pc"],
            "force_evaluations_rkf12": self.evaluations["rkf12"],
            "force_evaluations_pc": self.evaluations["pc"],
            "dt_proposed": self.rkf.h_prop,
            "rtol": float(self.system.physics.rtol),
            "atol": float(self.system.physics.atol),
        }

    def state(self) -> dict:
        return {"dt_next": self.dt_next, "mode": self.mode, "time": self.time, "steps_in_mode": self.steps_in_mode,
                "rkf_evals": list(self.rkf_evals), "pc_h_tol": list(self.pc_h_tol),
                "switch_log": [dict(e) for e in self.switch_log], "steps": dict(self.steps),
                "evaluations": dict(self.evaluations), "rkf12": self.rkf.state(), "pc": self.pc.state()}

    def restore(self, state: dict) -> None:
        """Continue from a checkpoint, keeping the step proposal; :meth:`resume` follows."""
        self.rkf.restore(state["rkf12"])
        self.pc.restore(state["pc"])  # the later one sets system.rate_evaluations; both hold the same value
        self.dt_next = state["dt_next"]
        self.mode = state["mode"]
        self.time = state["time"]
        self.steps_in_mode = state["steps_in_mode"]
        self.rkf_evals = deque(state["rkf_evals"], maxlen=WINDOW)
        self.pc_h_tol = deque(state["pc_h_tol"], maxlen=WINDOW)
        self.switch_log = [dict(e) for e in state["switch_log"]]
        self.steps = dict(state["steps"])
        self.evaluations = dict(state["evaluations"])
        self._sync_counts()
        self._restored = True

    def resume(self) -> None:
        """After a checkpoint's restore: the rates at the restored state are the particle fields the last
        step wrote (not evaluated again: see :meth:`ExplicitRK.resume`); the Courant step is derived from them."""
        hc = self.system.timestep()
        self.rkf._h_courant = self.pc._h_courant = hc
        if self.rkf.h_prop is None:
            self.rkf.h_prop = hc
        self._restored = False
        self.dt_next = self.active._dt_limit()
