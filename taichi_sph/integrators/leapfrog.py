"""Leapfrog kick-drift-kick with a global adaptive step (second order).

v^{1/2} = v^0 + dt/2 a^0;  x^1 = x^0 + dt v^{1/2};  v* = v^{1/2} + dt/2 a^0 (prediction for the
velocity-dependent viscosity, likewise u*);  a^1 = a(x^1, v*, u*);  v^1 = v^{1/2} + dt/2 a^1.
This is the KDK form used by Phantom (Price et al. 2018, PASA 35, e031, eqs. 68-71); h is
drifted with dh/dt = h div v / d as the first guess of the grad-h iteration.
"""
import taichi as ti

from .base import Integrator


@ti.data_oriented
class Leapfrog(Integrator):
    name = "leapfrog"
    order = 2

    def __init__(self, system):
        super().__init__(system)
        self.p = system.p
        self.p.require("v_half", like="v")
        self.hydro = system.hydro_on
        self.energy = system.evolve_energy
        if self.energy:
            self.p.require("u_half", like="u")

    @ti.kernel
    def _kick_drift(self, n: ti.i32, dt: ti.f64):
        for i in range(n):
            vh = self.p.v[i] + 0.5 * dt * self.p.a[i]
            self.p.v_half[i] = vh
            self.p.x[i] += dt * vh
            self.p.v[i] = vh + 0.5 * dt * self.p.a[i]
            if ti.static(self.energy):
                uh = self.p.u[i] + 0.5 * dt * self.p.dudt[i]
                self.p.u_half[i] = uh
                self.p.u[i] = uh + 0.5 * dt * self.p.dudt[i]
            if ti.static(self.hydro):
                self.system.hydro.predict_h(i, dt)

    @ti.kernel
    def _kick(self, n: ti.i32, dt: ti.f64):
        for i in range(n):
            self.p.v[i] = self.p.v_half[i] + 0.5 * dt * self.p.a[i]
            if ti.static(self.energy):
                self.p.u[i] = self.p.u_half[i] + 0.5 * dt * self.p.dudt[i]

    def step(self, dt_max: float) -> float:
        dt = min(self.dt_next, dt_max)
        n = self.system.n
        self._kick_drift(n, dt)
        self.system.rates(potential=dt >= dt_max)  # a step that ends on an output gives its potential
        self._kick(n, dt)
        self.accepted += 1
        self.dt_next = self.system.timestep()
        return dt
