"""The particle system of a run: particles, neighbour grid and force modules wired together.

:class:`System` is what integrators see: ``rates()`` fills the accelerations
(and du/dt with hydro) for the current state, ``timestep()`` gives the global
step limit, ``evolve_energy`` says whether u is integrated (else x and v only). Nothing
is built for a module that is off.
"""
import math

import numpy as np
import taichi as ti

from .kernels import make_kernel
from .neighbours import NeighbourSearch
from . import backend
from .errors import RunFailure
from .particles import ParticleStore


@ti.data_oriented
class System:
    def __init__(self, physics, capacity: int, units, extra_fields=()):
        self.physics = physics
        self.units = units
        self.dim = physics.dim
        self.hydro_on = physics.hydro
        self.gravity_on = bool(physics.gravity_softening)
        self.damping = float(physics.damping)
        names = ["x", "v", "a", "m", "h", "id", "dt_i", *extra_fields]
        if self.gravity_on:
            names.append("pot")
        self.p = ParticleStore(capacity, physics.dim, names, permutable=physics.hydro and physics.reorder_every > 0)
        self.kernel = None
        self.hydro = None
        if physics.hydro:
            from .hydro import SPHHydro

            self.kernel = make_kernel(physics.kernel, physics.dim)
            eta = physics.eta or self.kernel.default_eta
            if not physics.fixed_h and eta <= self.kernel.min_eta() * 1.05:
                raise ValueError(f"eta={eta:g}: with the {physics.kernel} kernel the smoothing-length equation has "
                                 f"no root for eta <= {self.kernel.min_eta():.3g} (a particle's own kernel peak "
                                 f"exceeds its density); allowed: eta > {1.05 * self.kernel.min_eta():.3g}, or fixed h")
            self.grid = NeighbourSearch(capacity, physics.dim, physics.box)
            physics.eos.bind(self.units)
            self.hydro = SPHHydro(self.p, self.grid, self.kernel, physics.eos, physics.viscosity,
                                  eta=eta, h_max=physics.h_max, h_tol=self._h_tol(physics),
                                  fixed_temperature=physics.fixed_temperature, hold_energy=physics.holds_energy,
                                  fixed_h=physics.fixed_h, courant_form=physics.courant_form)
            self.eta = eta
        if self.gravity_on:
            from .gravity import solver_class

            self.gravity = solver_class(physics.gravity_solver)(physics.G, softening=physics.gravity_softening, dim=3,
                                                                precision=physics.gravity_precision,
                                                                capacity=capacity)
        # u is integrated unless a relaxation holds it (Physics.fixed_temperature / fixed_energy)
        self.evolve_energy = physics.hydro and not physics.holds_energy
        self.dt_min_field = ti.field(self.p.real, ())
        self.bad_field = ti.field(ti.i64, ())
        self.rate_evaluations = 0
        self._rates_done = 0  # rates() calls (never restored: see potential())
        self._potential_key = None  # (rates() call, store writes) when rates() last computed pot
        self._active_list = None  # indices of the active particles (individual time steps, gravity)
        self._n_active = ti.field(ti.i32, ())

    def use_active_set(self) -> None:
        """Compute rates for the particles whose ``active`` flag is set (individual time steps);
        call before the first kernel compiles. Hydro runs only (a gravity-only run keeps global steps)."""
        if not self.hydro_on:
            raise ValueError("timestep=individual needs hydro (a gravity-only run keeps global steps)")
        if self.damping:
            raise ValueError("timestep=individual cannot be combined with damping (a relaxation)")
        self.p.require("active")
        if self.gravity_on:  # gravity apart from the hydro part of a: the integrator kicks them differently
            self.p.require("a_grav", like="a")
        self._active_list = ti.field(ti.i32, self.p.capacity)

    @ti.kernel
    def _list_active(self, n: ti.i32) -> ti.i32:
        """List the active particles and zero their a_grav (the gravity solver adds to it)."""
        # The list's order may vary (atomic slots); each target's force does not depend on it.
        self._n_active[None] = 0
        for i in range(n):
            if self.p.active[i]:
                self._active_list[ti.atomic_add(self._n_active[None], 1)] = i
                self.p.a_grav[i] = ti.Vector.zero(self.p.real, self.dim)
        return self._n_active[None]

    @ti.kernel
    def _add_gravity(self, n: ti.i32):
        for i in range(n):
            if self.p.active[i]:
                self.p.a[i] += self.p.a_grav[i]

    @staticmethod
    def _h_tol(physics) -> float:
        """Grad-h tolerance: 1e-4, or 1% of an adaptive integrator's rtol (so the solve's noise
        does not drive its error estimate), no tighter than the precision allows."""
        if physics.integrator not in ("rkf12", "rkf45", "auto"):
            return 1e-4
        floor = 1e-10 if backend.current().precision == "f64" else 1e-5
        return max(min(1e-4, 0.01 * physics.rtol), floor)

    @property
    def n(self) -> int:
        return self.p.n

    # ------------------------------------------------------------------ rates
    def rates(self, potential: bool = False, gravity: bool = True) -> None:
        """Accelerations (and du/dt) at the current state: of every particle, or, when the store
        has an ``active`` field (individual time steps), of the active ones (the others keep theirs).
        ``potential``: when every particle is a target, the same gravity pass also writes the potential
        (``pot``), which :meth:`potential` then returns until the next call: for an integrator whose
        step ends on an output with this call, the positions final. ``gravity=False`` (individual time
        steps): no gravity pass; each active particle's ``a_grav`` is added as it stands."""
        n = self.p.n
        if self.hydro_on:
            self.hydro.rates(n)
        else:
            self.p.a.fill(0.0)
        pot = None
        if self.gravity_on and not gravity:  # the active particles' a_grav kept (individual steps' frozen far part)
            self._add_gravity(n)
        elif self.gravity_on:
            n_active = n if self._active_list is None else self._list_active(n)
            pot = self.p.pot if potential and n_active == n else None
            if self._active_list is None:  # all: the direct sum's own order (and its exact momentum in mixed precision)
                self.gravity.accumulate(self.p.x, self.p.m, self.p.h, self.p.a, pot, n)
            else:  # individual time steps: into a_grav of the active, then added to their a
                if n_active < n:
                    self.gravity.accumulate(self.p.x, self.p.m, self.p.h, self.p.a_grav, None, n,
                                            targets=self._active_list, n_targets=n_active)
                else:
                    self.gravity.accumulate(self.p.x, self.p.m, self.p.h, self.p.a_grav, pot, n)
                self._add_gravity(n)
        if self.damping:
            self._damp(n, self.damping)
        self.rate_evaluations += 1
        self._rates_done += 1
        self._potential_key = (self._rates_done, self.p.writes) if pot is not None else None

    def reorder(self) -> None:
        """Sort every particle field by neighbour-grid cell (IDs travel with the particles), so
        neighbours sit close in memory. Changes no physics, only the order of sums (round-off).
        Call between steps: integrators keep their step-to-step state in the particle store."""
        if self.hydro_on:
            self.hydro.build_grid(self.p.n)
            self.p.permute(self.grid.sorted_index, self.p.n)
            self.hydro.build_grid(self.p.n)  # the grid indexes the new order

    @ti.kernel
    def _damp(self, n: ti.i32, rate: ti.f64):
        for i in range(n):
            self.p.a[i] -= rate * self.p.v[i]

    # -------------------------------------------------------------- time step
    @ti.kernel
    def _timestep(self, n: ti.i32, courant: ti.f64, accel: ti.f64) -> ti.f64:
        self.dt_min_field[None] = 1e30
        for i in range(n):
            a = self.p.a[i].norm()
            dt = accel * ti.sqrt(self.p.h[i] / (a + 1e-30))
            if ti.static(self.hydro_on):
                dt = ti.min(dt, self.hydro.courant_dt(i, courant))
            self.p.dt_i[i] = dt
            ti.atomic_min(self.dt_min_field[None], dt)
        return self.dt_min_field[None]

    def timestep(self) -> float:
        """Global step: min over particles of the Courant and acceleration limits."""
        dt = float(self._timestep(self.p.n, self.physics.courant, self.physics.accel_factor))
        return min(dt, self.physics.dt_max)

    def limiting_particle(self) -> dict:
        """The particle that sets the step, with its state and the criterion that limits it."""
        dt = self.p.get("dt_i")
        i = int(np.argmin(dt))
        info = {"particle": i, "dt": float(dt[i]), "x": self.p.get("x")[i].tolist(), "h": float(self.p.get("h")[i])}
        a = float(np.linalg.norm(self.p.get("a")[i]))
        acc_dt = self.physics.accel_factor * math.sqrt(info["h"] / (a + 1e-30))
        info["criterion"] = "acceleration" if math.isclose(acc_dt, info["dt"], rel_tol=1e-6) else "courant"
        if self.hydro_on:
            for k in ("rho", "u", "P", "cs"):
                info[k] = float(self.p.get(k)[i])
        return info

    # ------------------------------------------------------------ temperature
    @ti.kernel
    def _temperature(self, n: ti.i32):
        for i in range(n):
            self.p.T[i] = self.physics.eos.temperature(self.p.rho[i], self.p.u[i], self.p.mat[i])

    def temperatures(self):
        """Temperature (K) per particle from the EOS's estimate, or None if the EOS has none."""
        if not (self.hydro_on and hasattr(self.physics.eos, "temperature") and self.p.has("mat")):
            return None
        self.p.require("T")
        self._temperature(self.p.n)
        return self.p.get("T")

    # ---------------------------------------------------------------- checks
    #: The stages of a step in the order a NaN or inf spreads through them: a particle's own h or
    #: density, then its EOS state (P, c_s, from its own rho and u), then the accelerations and du/dt
    #: that its neighbours' pair terms share (and the u and v they kick), then positions. The root
    #: cause of a failure is the first particle of the earliest bad stage: its neighbours' P and c_s
    #: were computed before the bad value reached them.
    BAD_STAGES = ("smoothing length or density", "EOS state (P, c_s)",
                  "acceleration, du/dt, internal energy or velocity", "position")

    @ti.func
    def _bad(self, s) -> ti.i32:
        return ti.i32(not (s == s and ti.abs(s) < 1e300))

    @ti.kernel
    def _first_bad(self, n: ti.i32) -> ti.i64:
        """stage * n + index of the root-cause particle (see BAD_STAGES), or 4 n when all are finite."""
        self.bad_field[None] = ti.i64(4) * n
        for i in range(n):
            stage = 4
            if self._bad(self.p.x[i].sum()):
                stage = 3
            if self._bad(self.p.a[i].sum() + self.p.v[i].sum()):
                stage = 2
            if ti.static(self.hydro_on):
                if self._bad(self.p.dudt[i] + self.p.u[i]):
                    stage = 2
                if self._bad(self.p.P[i] + self.p.cs[i]):
                    stage = 1
                if self._bad(self.p.rho[i]):
                    stage = 0
            if self._bad(self.p.h[i]):
                stage = 0
            if stage < 4:
                ti.atomic_min(self.bad_field[None], ti.i64(stage) * n + i)
        return self.bad_field[None]

    def check_finite(self) -> None:
        """Raise :class:`RunFailure` naming the root-cause particle of a NaN or inf (see BAD_STAGES)."""
        n = self.p.n
        code = int(self._first_bad(n))
        if code < 4 * n:
            stage, i = divmod(code, n)
            keys = ("x", "v", "a", "h", "u", "rho", "P", "cs", "dudt")
            state = {k: self.p.get(k)[i].tolist() for k in self.p.fields if k in keys}
            bad = [k for k, v in state.items() if not np.all(np.isfinite(v))]
            spread = {k: int(np.count_nonzero((~np.isfinite(self.p.get(k))).reshape(n, -1).any(axis=1)))
                      for k in ("x", "a") if k in self.p.fields}
            who = f"ID {int(self.p.get('id')[i])}" + (f", material {int(self.p.get('mat')[i])}" if self.p.has("mat") else "")
            exc = RunFailure(f"non-finite value at particle {i} ({who}) in {', '.join(bad)}, first bad in its "
                             f"{self.BAD_STAGES[stage]} (particles with a non-finite x: {spread.get('x', 0)}, "
                             f"a: {spread.get('a', 0)}): {state}")
            exc.particle = i
            raise exc

    # ------------------------------------------------------------ diagnostics
    def potential(self) -> np.ndarray:
        """Gravitational potential per unit mass at the current positions: the last :meth:`rates` call's
        if it computed it and no host write of the particles came since, else an extra O(N^2) pass."""
        if self._potential_key != (self._rates_done, self.p.writes):
            self.p.require("a_scratch", like="a")
            self.gravity.accumulate(self.p.x, self.p.m, self.p.h, self.p.a_scratch, self.p.pot, self.p.n)
        return self.p.get("pot")

    def diagnostics(self) -> dict:
        """Mass, momentum, angular momentum (about the origin) and energies, in f64 on the host."""
        state = {k: a.astype(np.float64) for k, a in self.p.read(("m", "x", "v", "u") if self.hydro_on
                                                                 else ("m", "x", "v")).items()}
        m, x, v = state["m"], state["x"], state["v"]
        ekin = 0.5 * float(np.sum(m * np.sum(v * v, axis=1)))
        eint = float(np.sum(m * state["u"])) if self.hydro_on else 0.0
        epot = 0.5 * float(np.sum(m * self.potential())) if self.gravity_on else 0.0
        x3 = np.zeros((len(m), 3))
        v3 = np.zeros((len(m), 3))
        x3[:, : self.dim] = x
        v3[:, : self.dim] = v
        mom = (m[:, None] * v3).sum(axis=0)
        ang = (m[:, None] * np.cross(x3, v3)).sum(axis=0)
        return {
            "mass": float(m.sum()),
            "momentum": mom.tolist(),
            "angular_momentum": ang.tolist(),
            "momentum_scale": float(np.sum(m * np.linalg.norm(v3, axis=1))),
            "angular_momentum_scale": float(np.sum(m * np.linalg.norm(np.cross(x3, v3), axis=1))),
            "kinetic_energy": ekin,
            "internal_energy": eint,
            "potential_energy": epot,
            "total_energy": ekin + eint + epot,
        }
