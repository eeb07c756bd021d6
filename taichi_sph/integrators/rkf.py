"""Embedded Runge-Kutta-Fehlberg integrators with adaptive global steps.

References: E. Fehlberg (1969), "Low-order classical Runge-Kutta formulas with
stepsize control and their application to some heat transfer problems", NASA
TR R-315 (the 1(2) pair, and the 4(5) pair of his 1968 NASA TR R-287 that is
restated there); Benz (1986) used the low-order RKF for giant impacts.

Which solution is propagated:

* ``rkf12``: the *lower*-order one, as Fehlberg designed the pair: y1 = y + h (k1/256
  + 255 k2/256), k2 at the half step; error estimate TE = yhat1 - y1 = (h/512) (k3 - k1)
  with k3 = f(y1), which is also the next step's k1 (FSAL; propagating yhat1 would
  cost a third evaluation). Two force evaluations per accepted step and per rejected
  attempt. Global order 1, with the tiny error constant 1/512 of a near-midpoint
  rule: at coarse steps the second-order term can dominate the measured error.
* ``rkf45``: the *fifth*-order solution (weights b5: local extrapolation, as in GSL's
  rkf45 and most RKF45 codes); TE = h sum (b5 - b4)_j k_j is the local error of the
  embedded fourth-order solution, so the controller is conservative for the
  propagated one. Six evaluations per accepted step (five stages plus the rates at
  the new state, the next k1), five per rejected attempt. Global order 5. (With
  Fehlberg's own choice, b4, the orbit test measures slopes 4.5-4.8 at 400-1600
  steps per orbit: pre-asymptotic, so the cleaner fifth-order variant is used.)

The state is x, v (and u when the System's ``evolve_energy``), with
derivatives v, a (and du/dt). Smoothing lengths are not integrated: each
``system.rates()`` solves the grad-h density at the stage positions starting
from the current h, so after an accepted step h is what the density solve left
at the new state. A rejected attempt restores x, v, u, h, a, du/dt of the step's
start from the saved copies, so the retry starts from exactly the same data.

Error norm (one number per attempt)::

    err = max over particles i, quantities q in {x, v, u} and components k of
          |TE_q,ik| / (atol * S_q + rtol * max(|q_ik(t)|, |q_ik(t+h)|))

with per-quantity scales S_q from the state at the step start, so that ``atol``
is relative to typical magnitudes of the run rather than to code units:

* S_x = max(rms distance of the particles from their (unweighted) mean position,
  mean h) -- the size of the system (the mean h for a single particle), computed
  as sqrt(<|x|^2> - |<x>|^2);
* S_v = sqrt(<|v - <v>|^2> + <c_s^2>) (sound speed only with hydro); when that is
  zero (a static start without hydro), the free-fall scale sqrt(S_x rms|a|);
* S_u = rms u.

A non-finite error counts as a rejection. Controller (Hairer, Norsett & Wanner
1993, sec. II.4): h_new = h * clip(S err^(-1/(p+1)), 0.2, 5) with S = 0.9 and p
the lower order of the pair (1 for rkf12, 4 for rkf45); reject when err > 1 and
retry with the shrunk step. The step taken is min(proposal, system.timestep()
(the Courant and acceleration limits and Physics.dt_max), dt_max of the call).
When the Courant limit or dt_max shortened a step, the proposal is not reduced
to 5x that short step: it keeps the previous proposal unless the error measured
on the short step asks for less. ``rtol``/``atol`` are read from
``system.physics`` at every step. The first proposal is system.timestep().
"""
import math

import taichi as ti

from ..reduce import BlockSum
from ..errors import RunFailure
from .base import Integrator

SAFETY = 0.9
GROW_MAX = 5.0
SHRINK_MIN = 0.2
MAX_REJECTIONS = 60  # consecutive rejections of one step before the run is declared failed
NMAX = 6  # most stages of a tableau here (kernel arguments are padded to this length)


@ti.data_oriented
class ExplicitRK(Integrator):
    """An explicit Runge-Kutta step on the System's state (x, v[, u]) with an optional error estimate.

    Tableau: ``A[s]`` (s = 1 .. S-1) gives the stage-s state y0 + h sum_j A[s][j] k_j;
    ``B`` the propagated solution's weights over k_0 .. k_{S-1}; ``E`` the local
    error estimate's weights (TE = h sum_j E_j k_j). With ``FSAL`` the last stage's
    state is the new state, so its rates are the next step's k_0 (``B`` must then
    equal ``A[S-1]`` padded with 0). Without ``FSAL`` the new state is formed after
    the last stage and the rates are evaluated there.
    """

    name = "explicit_rk"
    order = 0  # order of the propagated solution
    error_order = 1  # order p of the solution the error estimate refers to (the pair's lower order)
    A: tuple = ()
    B: tuple = ()
    E: tuple = ()
    FSAL = False
    adaptive = True

    def __init__(self, system):
        super().__init__(system)
        self.p = p = system.p
        self.hydro = system.hydro_on  # sound speeds in the velocity error scale
        self.energy = system.evolve_energy  # u is a state variable
        self.dim = system.dim
        self.S = S = len(self.A)
        real, cap = p.real, p.capacity
        # stored stages k_0 .. k_{S-2} as (stage, particle) fields; k_{S-1} lives in p.v / p.a / p.dudt
        self.kx = ti.Vector.field(self.dim, real, shape=(S - 1, cap))
        self.kv = ti.Vector.field(self.dim, real, shape=(S - 1, cap))
        self.ku = ti.field(real, shape=(S - 1, cap)) if self.energy else None
        p.require("rk_x0", like="x").require("rk_h0", like="h")
        if self.energy:
            p.require("rk_u0", like="u")
        self.x0 = p.rk_x0
        self.h0 = p.rk_h0
        self.u0 = p.rk_u0 if self.energy else None
        # coefficients travel as kernel arguments (no fields to fill: each fill compiles a kernel)
        pad = lambda c: ti.Vector(list(c) + [0.0] * (NMAX - len(c)), ti.f64)  # noqa: E731
        self._rows = [pad(row) for row in self.A]
        self._b = pad(self.B)
        self._e = pad(self.E)
        self.acc = ti.field(ti.f64, shape=1)  # the error norm (a max: exact whatever the order)
        self.moments = BlockSum(self, 16, cap)  # sums over the start state: the error scales
        self.h_prop = None  # the controller's proposal (tolerance step), before the Courant cap
        self._h_courant = None  # system.timestep() at the current state
        self.time = 0.0
        self.last_err = 0.0
        self.last_dt = 0.0
        self.estimate_error = self.adaptive
        self._restored = False

    # ------------------------------------------------------------- kernels
    # One kernel per task with the stage index and the coefficients as run-time data:
    # each integrator instance compiles two kernels (plus _restore at the first rejection).
    @ti.kernel
    def _stage(self, n: ti.i32, dt: ti.f64, s: ti.i32, a: ti.types.vector(6, ti.f64)):
        """Store the rates just evaluated as k_{s-1}; set the stage-s state y0 + dt sum_j A[s][j] k_j.

        At s = 1 also save the step's start state.
        """
        d = ti.static(self.dim)
        for i in range(n):
            if s == 1:
                self.x0[i] = self.p.x[i]
                self.h0[i] = self.p.h[i]
                if ti.static(self.energy):
                    self.u0[i] = self.p.u[i]
            self.kx[s - 1, i] = self.p.v[i]
            self.kv[s - 1, i] = self.p.a[i]
            if ti.static(self.energy):
                self.ku[s - 1, i] = self.p.dudt[i]
            sx = ti.Vector.zero(ti.f64, d)  # stage sums in f64 whatever the field precision
            sv = ti.Vector.zero(ti.f64, d)
            su = ti.cast(0.0, ti.f64)
            for j in ti.static(range(self.S - 1)):  # a[j] = 0 for j >= s
                c = a[j]
                if c != 0.0:
                    sx += c * self.kx[j, i]
                    sv += c * self.kv[j, i]
                    if ti.static(self.energy):
                        su += c * self.ku[j, i]
            self.p.x[i] = ti.cast(self.x0[i] + dt * sx, self.p.real)
            self.p.v[i] = ti.cast(self.kx[0, i] + dt * sv, self.p.real)
            if ti.static(self.energy):
                self.p.u[i] = ti.cast(self.u0[i] + dt * su, self.p.real)

    @ti.kernel
    def _restore(self, n: ti.i32):
        """Back to the step's start (state, h and the start rates) after a rejected attempt."""
        for i in range(n):
            self.p.x[i] = self.x0[i]
            self.p.v[i] = self.kx[0, i]
            self.p.a[i] = self.kv[0, i]
            self.p.h[i] = self.h0[i]
            if ti.static(self.energy):
                self.p.u[i] = self.u0[i]
                self.p.dudt[i] = self.ku[0, i]

    @ti.func
    def block_sum_term(self, i):
        """Particle i's share of the start state's moments behind the error scales:
        [0:d] x, [d:2d] v, 2d |x|^2, 2d+1 |v|^2, 2d+2 c_s^2, 2d+3 u^2, 2d+4 |a|^2, 2d+5 h."""
        d = ti.static(self.dim)
        t = ti.Vector.zero(ti.f64, 16)
        for k in ti.static(range(d)):
            t[k] = self.p.x[i][k]
            t[d + k] = self.p.v[i][k]
        t[2 * d] = self.p.x[i].norm_sqr()
        t[2 * d + 1] = self.p.v[i].norm_sqr()
        if ti.static(self.hydro):
            t[2 * d + 2] = self.p.cs[i] * self.p.cs[i]
        if ti.static(self.energy):
            t[2 * d + 3] = self.p.u[i] * self.p.u[i]
        t[2 * d + 4] = self.p.a[i].norm_sqr()
        t[2 * d + 5] = self.p.h[i]
        return t

    @ti.func
    def _ratio(self, te, y0, y1, scale, atol, rtol):
        q = ti.abs(te) / (atol * scale + rtol * ti.max(ti.abs(y0), ti.abs(y1)) + 1e-300)
        if not q == q:  # NaN: reject
            q = 1e300
        return q

    @ti.kernel
    def _finish(self, n: ti.i32, dt: ti.f64, atol: ti.f64, rtol: ti.f64, write: ti.i32,
                b: ti.types.vector(6, ti.f64), e: ti.types.vector(6, ti.f64)) -> ti.f64:
        """Form the new state if ``write`` (else it is the current one: FSAL) and return the error norm."""
        d = ti.static(self.dim)
        last = ti.static(self.S - 1)
        # error scales from the start state's moments (see the module docstring)
        mom = self.moments.total[None]
        mx2 = ti.cast(0.0, ti.f64)
        mv2 = ti.cast(0.0, ti.f64)
        for k in ti.static(range(d)):
            mx2 += (mom[k] / n) ** 2
            mv2 += (mom[d + k] / n) ** 2
        sx = ti.max(ti.sqrt(ti.max(mom[2 * d] / n - mx2, 0.0)), mom[2 * d + 5] / n)
        sv2 = ti.max(mom[2 * d + 1] / n - mv2, 0.0) + mom[2 * d + 2] / n
        if sv2 <= 0.0:
            sv2 = sx * ti.sqrt(mom[2 * d + 4] / n)
        sv = ti.sqrt(sv2)
        su = ti.sqrt(mom[2 * d + 3] / n)
        self.acc[0] = 0.0
        for i in range(n):
            kxl = ti.cast(self.p.v[i], ti.f64)
            kvl = ti.cast(self.p.a[i], ti.f64)
            kul = ti.cast(0.0, ti.f64)
            if ti.static(self.energy):
                kul = ti.cast(self.p.dudt[i], ti.f64)
            if write:
                bl = b[last]
                yx = bl * kxl
                yv = bl * kvl
                yu = bl * kul
                for j in ti.static(range(last)):
                    c = b[j]
                    if c != 0.0:
                        yx += c * self.kx[j, i]
                        yv += c * self.kv[j, i]
                        if ti.static(self.energy):
                            yu += c * self.ku[j, i]
                self.p.x[i] = ti.cast(self.x0[i] + dt * yx, self.p.real)
                self.p.v[i] = ti.cast(self.kx[0, i] + dt * yv, self.p.real)
                if ti.static(self.energy):
                    self.p.u[i] = ti.cast(self.u0[i] + dt * yu, self.p.real)
            el = e[last]
            ex = el * kxl
            ev = el * kvl
            eu = el * kul
            for j in ti.static(range(last)):
                c = e[j]
                if c != 0.0:
                    ex += c * self.kx[j, i]
                    ev += c * self.kv[j, i]
                    if ti.static(self.energy):
                        eu += c * self.ku[j, i]
            r = ti.cast(0.0, ti.f64)
            for k in ti.static(range(d)):
                r = ti.max(r, self._ratio(dt * ex[k], self.x0[i][k], self.p.x[i][k], sx, atol, rtol))
                r = ti.max(r, self._ratio(dt * ev[k], self.kx[0, i][k], self.p.v[i][k], sv, atol, rtol))
            if ti.static(self.energy):
                r = ti.max(r, self._ratio(dt * eu, self.u0[i], self.p.u[i], su, atol, rtol))
            ti.atomic_max(self.acc[0], r)
        return self.acc[0]

    # ------------------------------------------------------------- driver
    def start(self) -> None:
        self.system.rates()
        if not self._restored:  # a restored state keeps its step proposal
            self.h_prop = None
        self.resume()

    def _dt_limit(self) -> float:
        return min(self.h_prop, self._h_courant) if self.adaptive else self._h_courant

    def _attempt(self, n: int, dt: float) -> float:
        """Run the stages of one attempt of size dt; return the error norm (0 without an estimate)."""
        self.moments.run(n)  # at the start state, before stage 1 moves it
        for s in range(1, self.S):
            self._stage(n, dt, s, self._rows[s])
            self.system.rates()
        if not (self.estimate_error or not self.FSAL):
            return 0.0
        phys = self.system.physics
        return float(self._finish(n, dt, float(phys.atol), float(phys.rtol), int(not self.FSAL), self._b, self._e))

    def _factor(self, err: float) -> float:
        """Unclipped controller factor S err^(-1/(p+1))."""
        if not math.isfinite(err):
            return 0.0
        if err <= 0.0:
            return math.inf
        return SAFETY * err ** (-1.0 / (self.error_order + 1))

    def step(self, dt_max: float) -> float:
        n = self.system.n
        limit = min(self._h_courant, dt_max)
        tries = 0
        while True:
            dt = min(self.h_prop, limit) if self.adaptive else limit
            err = self._attempt(n, dt)
            if not self.adaptive or err <= 1.0:
                break
            self._restore(n)
            self.rejected += 1
            tries += 1
            self.h_prop = dt * max(SHRINK_MIN, min(self._factor(err), 1.0))
            floor = self.system.physics.dt_min
            if tries >= MAX_REJECTIONS or (floor > 0 and self.h_prop < floor):
                raise RunFailure(f"{self.name}: step rejected {tries} times at t={self.time:.6g} "
                                 f"(error norm {err:.3e}); proposed step {self.h_prop:.3e}, dt_min={floor:.3e}")
        if not self.FSAL:
            self.system.rates()
        self.accepted += 1
        self.time += dt
        self.last_err, self.last_dt = err, dt
        if self.adaptive:
            est = dt * self._factor(err)
            cap = GROW_MAX * dt if dt >= self.h_prop else max(GROW_MAX * dt, self.h_prop)
            self.h_prop = min(max(est, SHRINK_MIN * dt), cap)
        self._h_courant = self.system.timestep()
        self.dt_next = self._dt_limit()
        return dt

    # ------------------------------------------------------------ reports
    def counters(self) -> dict:
        out = super().counters()
        out.update({"order": self.order, "propagated_solution_order": self.order,
                    "last_error_norm": self.last_err})
        if self.adaptive:
            out.update({"dt_proposed": self.h_prop, "rtol": float(self.system.physics.rtol),
                        "atol": float(self.system.physics.atol)})
        return out

    def state(self) -> dict:
        return {"dt_next": self.dt_next, "accepted": self.accepted, "rejected": self.rejected,
                "h_prop": self.h_prop, "time": self.time, "last_err": self.last_err, "last_dt": self.last_dt,
                "force_evaluations": self.system.rate_evaluations}

    def restore(self, state: dict) -> None:
        """Continue from a checkpoint, with the saved step proposal; :meth:`resume` follows."""
        self.dt_next = state["dt_next"]
        self.accepted = state["accepted"]
        self.rejected = state["rejected"]
        self.h_prop = state.get("h_prop")
        self.time = state.get("time", 0.0)
        self.last_err = state.get("last_err", 0.0)
        self.last_dt = state.get("last_dt", 0.0)
        if "force_evaluations" in state:
            self.system.rate_evaluations = state["force_evaluations"]
        self._restored = True

    def resume(self) -> None:
        """After a checkpoint's restore: the rates at the restored state (the next step's k_1) are the
        particle fields the last step's final evaluation wrote, so they are not evaluated again (a new
        density solve from the converged h would differ in the last bits); only the Courant step is
        derived from them, as at the end of :meth:`step`."""
        self._h_courant = self.system.timestep()
        if self.h_prop is None:
            self.h_prop = self._h_courant
        self._restored = False
        self.dt_next = self._dt_limit()


@ti.data_oriented
class RKF12(ExplicitRK):
    """Runge-Kutta-Fehlberg 1(2) (Fehlberg 1969, NASA TR R-315), adaptive, FSAL.

    Propagates the first-order solution (global order 1); the embedded second-order
    solution only gives the error estimate (h/512)(k3 - k1). Two force evaluations per
    step. Benz (1986) used this low-order RKF for giant impacts.
    """

    name = "rkf12"
    order = 1
    error_order = 1
    A = ((), (0.5,), (1.0 / 256.0, 255.0 / 256.0))
    B = (1.0 / 256.0, 255.0 / 256.0, 0.0)
    E = (-1.0 / 512.0, 0.0, 1.0 / 512.0)  # yhat1 - y1 = h/512 (k3 - k1)
    FSAL = True


_B4 = (25.0 / 216.0, 0.0, 1408.0 / 2565.0, 2197.0 / 4104.0, -1.0 / 5.0, 0.0)
_B5 = (16.0 / 135.0, 0.0, 6656.0 / 12825.0, 28561.0 / 56430.0, -9.0 / 50.0, 2.0 / 55.0)


@ti.data_oriented
class RKF45(ExplicitRK):
    """Runge-Kutta-Fehlberg 4(5) (Fehlberg 1969, NASA TR R-315; the pair of NASA TR R-287), adaptive.

    Propagates the fifth-order solution (local extrapolation; global order 5); the
    embedded fourth-order one gives the error estimate, and the controller exponent is
    1/(4+1). Six force evaluations per accepted step.
    """

    name = "rkf45"
    order = 5
    error_order = 4
    A = ((),
         (0.25,),
         (3.0 / 32.0, 9.0 / 32.0),
         (1932.0 / 2197.0, -7200.0 / 2197.0, 7296.0 / 2197.0),
         (439.0 / 216.0, -8.0, 3680.0 / 513.0, -845.0 / 4104.0),
         (-8.0 / 27.0, 2.0, -3544.0 / 2565.0, 1859.0 / 4104.0, -11.0 / 40.0))
    B4 = _B4
    B5 = _B5
    B = _B5
    E = tuple(b5 - b4 for b4, b5 in zip(_B4, _B5))
    FSAL = False
