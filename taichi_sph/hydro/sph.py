"""SPH hydrodynamics with variable smoothing lengths (grad-h formulation).

Equations (Springel & Hernquist 2002, MNRAS 333, 649; Price 2012, JCP 231, 759,
eqs. 10-12, 33, 35), the seed's scheme (Benz 1986) with grad-h terms:

* density:  rho_i = sum_j m_j W(r_ij, h_i),  h_i = eta (m_i / rho_i)^(1/d) (or h_i held fixed,
  Omega_i = 1: the seed's choice, ``fixed_h``), solved by
  Newton-Raphson on f(h) = rho_sum(h) - m_i (eta/h)^d, safeguarded by bisection: each
  iterate narrows a bracket [h_lo, h_hi] of the root (f < 0: h too small), and after
  ``NEWTON_ITERATIONS`` the step is the bracket's geometric midpoint, or, while one end
  is still open, a step of x1.3 / x0.75 towards it (Newton with a bracketing and
  bisection safeguard, as ``rtsafe`` in Press et al., Numerical Recipes, sec. 9.4), so a
  particle whose Newton iterates cycle or creep (few neighbours, Omega near 0) converges;
* Omega_i = 1 + h_i / (d rho_i) sum_j m_j dW_ij(h_i)/dh;
* momentum: dv_i/dt = -sum_j m_j [P_i/(Omega_i rho_i^2) grad W_ij(h_i)
  + P_j/(Omega_j rho_j^2) grad W_ij(h_j) + Pi_ij gradbar W_ij];
* energy:   du_i/dt = P_i/(Omega_i rho_i^2) sum_j m_j v_ij . grad W_ij(h_i)
  + 1/2 sum_j m_j Pi_ij v_ij . gradbar W_ij,

with gradbar W the mean of the two kernels' gradients and Pi_ij the artificial
viscosity of :mod:`.viscosity`. Each pair term is antisymmetric in i, j, so the
linear momentum is conserved to round-off. Velocity divergence and curl (for
the Balsara switch and dh/dt) are gathered in the density loop:
div v_i = -1/(Omega_i rho_i) sum_j m_j v_ij . grad W_ij(h_i) (Price 2012 eq. 97).

The pairs come from a :class:`~taichi_sph.neighbours.NeighbourList` listed from the grid at the
start of each density solve (a particle it does not hold is gathered from the grid); each pair's
terms are formed branch-free and weighted by 0 beyond the support.
"""
import math

import numpy as np
import taichi as ti

from ..errors import HRunaway
from ..neighbours import NeighbourList

NEWTON_ITERATIONS = 10  # Newton-Raphson iterations of the h solve before bisection takes over
NO_BOUND = 1e30  # an open end of the bracket (fits f32)
SIGNAL_BETA = 3.0  # beta of the signal velocity v_sig,ij = c_i + c_j - beta w_ij (Price 2012 eq. 103; SWIFT)
LIST_SKIN = 1.05  # the neighbour list holds j within 1.05 H_i (and H_j): room for h to grow in the solve
LIST_SLOTS_MAX = 256  # a particle with more neighbours than its slots is gathered from the grid


def list_slots(dim: int, support: float, eta: float, skin: float = LIST_SKIN) -> int:
    """Neighbour-list slots per particle: 1.6 x the neighbours in a sphere of radius skin x support x
    eta x (mean spacing) (a margin for the symmetric pairs and uneven h), a multiple of 16."""
    volume = {1: 2.0, 2: math.pi, 3: 4.0 / 3.0 * math.pi}[dim]
    expected = volume * (skin * support * eta) ** dim
    return int(min(LIST_SLOTS_MAX, 16 * math.ceil(1.6 * expected / 16)))


@ti.data_oriented
class SPHHydro:
    """Hydro forces on a :class:`~taichi_sph.particles.ParticleStore`.

    ``grid`` is the run's :class:`~taichi_sph.neighbours.NeighbourSearch`, ``kernel`` a
    :class:`~taichi_sph.kernels.Kernel`, ``eos`` an EOS with ``pressure_soundspeed``,
    ``viscosity`` a :class:`Viscosity` or None, ``h_max`` the smoothing-length cap.
    ``fixed_temperature`` (K) / ``hold_energy``: relaxation only (see :class:`~taichi_sph.physics.Physics`).
    """

    FIELDS = ("x", "v", "a", "m", "h", "u", "dudt", "rho", "P", "cs", "omega", "divv", "curlv",
              "vsig", "n_ngb", "balsara", "h_done", "pterm")

    def __init__(self, particles, grid, kernel, eos, viscosity, eta, h_max, h_tol=1e-4, max_iter=60,
                 fixed_temperature=None, hold_energy=False, fixed_h=False, courant_form="monaghan"):
        self.p = particles.require(*self.FIELDS)
        self.grid = grid
        self.kernel = kernel
        self.eos = eos
        self.dim = particles.dim
        self.use_viscosity = viscosity is not None
        self.alpha = viscosity.alpha if viscosity else 0.0
        self.beta = viscosity.beta if viscosity else 0.0
        self.use_balsara = bool(viscosity and viscosity.balsara)
        self.eta2 = viscosity.eta2 if viscosity else 0.01
        self.use_mat = particles.has("mat")
        self.eta = float(eta)
        self.h_max = float(h_max)
        self.h_tol = float(h_tol)
        self.max_iter = max_iter
        self.set_u_from_temperature = fixed_temperature is not None  # compile-time switches
        self.fixed_temperature = float(fixed_temperature or 0.0)
        self.hold_energy = hold_energy  # du/dt = 0
        self.fixed_h = fixed_h  # h never changes: one density pass, Omega = 1
        self.signal_velocity = courant_form == "signal_velocity"  # vsig and courant_dt's form
        self.newton_iterations = NEWTON_ITERATIONS  # read when the kernels compile (0: bisect once bracketed)
        self.support = kernel.support
        self.real = particles.real
        self.bits = ti.i64 if self.real == ti.f64 else ti.i32  # an integer as wide as the reals
        self.levels = grid.levels
        self.h_lo = ti.field(particles.real, particles.capacity)  # bracket of the h solve's root
        self.h_hi = ti.field(particles.real, particles.capacity)
        self.unsolved = ti.field(ti.i32, particles.capacity)  # 1: not solved this evaluation (inactive)
        self.overflowed = 0  # particles whose neighbours overflowed their lists (gathered from the grid)
        self.pairs = NeighbourList(self.p.x, self.p.h, self.support, list_slots(self.dim, self.support, self.eta),
                                   LIST_SKIN)

    # ---------------------------------------------------------------- pairs
    @ti.func
    def each_pair(self, i, work: ti.template(), acc: ti.template(), grid_fallback: ti.template(),
                   symmetric: ti.template()):
        """Call ``work(i, j, dx, acc)`` for particle i's listed neighbours; with ``grid_fallback`` (some
        list overflowed its slots) a particle the list does not hold is gathered from the grid instead,
        with the grid's ``symmetric`` reach (every j with r_ij < H_j too) or only j within H_i."""
        if ti.static(grid_fallback):
            if self.pairs.holds(i, self.p.h[i]):
                self.pairs.for_each(i, self.grid, work, acc)
            else:
                self.grid.for_each_neighbour(i, self.p.x[i], self.support * self.p.h[i], work, acc, symmetric)
        else:
            self.pairs.for_each(i, self.grid, work, acc)

    # ---------------------------------------------------------------- density
    @ti.func
    def _density_work(self, i, j, dx, acc: ti.template()):
        # branch-free: every pair's terms are formed and those beyond the support weighted by 0
        r2 = dx.dot(dx)
        hi = self.p.h[i]
        inside = r2 < (self.support * hi) ** 2
        r = ti.sqrt(r2)
        w, dwdr, dwdh = self.kernel.terms(r, 1.0 / hi)
        mj = ti.select(inside, self.p.m[j], 0.0)
        acc[0] += mj * w
        acc[1] += mj * dwdh
        acc[2] += ti.select(inside, 1.0, 0.0)
        g = ti.select(r > 0.0, mj * dwdr / r, 0.0) * dx  # m_j grad_i W_ij(h_i); 0 for j = i
        vij = self.p.v[i] - self.p.v[j]
        acc[3] += vij.dot(g)
        if ti.static(self.dim == 2):
            acc[4] += vij[0] * g[1] - vij[1] * g[0]
        if ti.static(self.dim == 3):
            c = vij.cross(g)
            acc[4] += c[0]
            acc[5] += c[1]
            acc[6] += c[2]

    @ti.kernel
    def _density_iteration(self, n: ti.i32, it: ti.i32, grid_fallback: ti.template()) -> ti.types.vector(3, ti.i32):
        """One pass of the h solve over the unconverged particles. Returns (particles left unconverged,
        of them those whose h left their neighbour list's skin (marked to be listed again), and those
        whose support outgrew their grid level): one read per pass."""
        left = 0
        stale = 0
        outgrown = 0
        d = ti.static(self.dim)
        for i in range(n):
            if it == 0:
                self.h_lo[i] = 0.0
                self.h_hi[i] = NO_BOUND
            if self.p.h_done[i] == 0:
                acc = ti.Vector([0.0] * 7)
                self.each_pair(i, self._density_work, acc, grid_fallback, False)
                hi = self.p.h[i]
                rho = acc[0]
                rho_h = self.p.m[i] * (self.eta / hi) ** d
                f = rho - rho_h
                omega = 1.0 + hi / (d * rho) * acc[1]
                capped = hi >= self.h_max and f < 0.0
                if ti.static(self.fixed_h):  # h as given: the first pass is the density
                    capped = True
                if ti.abs(f) <= self.h_tol * rho_h or capped:
                    self.p.h_done[i] = 1
                    if capped:
                        omega = 1.0  # h fixed: no dh/drho term
                    self.p.rho[i] = rho
                    self.p.omega[i] = omega
                    self.p.n_ngb[i] = ti.cast(acc[2], ti.i32)
                    norm = 1.0 / (omega * rho)
                    self.p.divv[i] = -norm * acc[3]
                    self.p.curlv[i] = norm * ti.sqrt(acc[4] ** 2 + acc[5] ** 2 + acc[6] ** 2)
                else:
                    if f < 0.0:
                        self.h_lo[i] = ti.max(self.h_lo[i], hi)
                    else:
                        self.h_hi[i] = ti.min(self.h_hi[i], hi)
                    dfdh = acc[1] + d * rho_h / hi
                    h_new = hi * (rho_h / rho) ** (1.0 / d)  # fixed-point fallback
                    if dfdh > 0.0 and omega > 0.1:
                        h_new = hi - f / dfdh
                    h_new = ti.min(ti.max(h_new, 0.75 * hi), 1.3 * hi)
                    if it >= ti.static(self.newton_iterations):  # bracket the root, then bisect
                        if self.h_lo[i] > 0.0 and self.h_hi[i] < NO_BOUND:
                            h_new = ti.sqrt(self.h_lo[i] * self.h_hi[i])
                        elif f < 0.0:
                            h_new = 1.3 * hi
                        else:
                            h_new = 0.75 * hi
                    self.p.h[i] = ti.min(h_new, self.h_max)
                    left += 1
                    outgrown += ti.select(self.grid.grow(i, self.p.h[i]), 0, 1)
            stale += self.pairs.mark(i, self.p.h_done[i] == 0)
        return ti.Vector([left, stale, outgrown])

    @ti.kernel
    def _reset_done(self, n: ti.i32):
        for i in range(n):
            self.p.h_done[i] = 0
            if ti.static(self.masked):  # individual time steps: only active particles are solved
                self.p.h_done[i] = 1 - self.p.active[i]
            self.unsolved[i] = self.p.h_done[i]

    @property
    def masked(self) -> bool:
        """Whether density and forces are computed for the active particles only (the store has
        an ``active`` field: individual time steps); read when the kernels compile."""
        return self.p.has("active")

    def build_grid(self, n: int) -> None:
        """Rebin the particles by position and kernel support."""
        self.grid.rebuild(self.p.x, n, self.p.h, self.support)

    def list_pairs(self, n: int) -> None:
        """Rebin the particles and list the neighbours of those to be solved (all, or with individual time
        steps the active ones) at the current x and h."""
        self._reset_done(n)
        self.build_grid(n)
        self.list_neighbours(n)

    def list_neighbours(self, n: int) -> None:
        """List the neighbours of the particles to be solved, from the grid as it is (:class:`NeighbourList`)."""
        self.overflowed = self.pairs.build(self.grid, n, self.unsolved)
        self.grid.check()  # the grid's sizing, read after the list's count (the device has finished)

    @property
    def grid_fallback(self) -> bool:
        """Whether some particle's neighbours overflowed its list, so the passes also gather from the grid
        (a second compilation of the density and force kernels, made only when a run needs it)."""
        return self.overflowed > 0

    def compute_density(self, n: int) -> None:
        """Grad-h density, Omega, div v and |curl v| for the first n particles; rebuilds the grid and the
        neighbour list. A particle whose h leaves the list's skin is listed again before the next pass;
        if any was, or the grid was rebuilt for a grown h, all are listed again at the end, so that the
        forces have every pair."""
        self.list_pairs(n)
        relist = False
        for it in range(self.max_iter):
            left, stale, outgrown = (int(c) for c in self._density_iteration(n, it, self.grid_fallback))
            if left == 0:
                if relist:
                    self.list_neighbours(n)
                break
            if outgrown:
                self.grid.rebuild(self.p.x, n, self.p.h, self.support)
                self.grid.check()
                relist = True
            if stale:
                relist = True
                self.overflowed += self.pairs.relist_marked(self.grid, n)
        else:
            done = self.p.get("h_done")
            i = int(np.flatnonzero(done == 0)[0])
            raise HRunaway(
                f"smoothing length of particle {i} did not converge in {self.max_iter} iterations "
                f"(x={self.p.get('x')[i]}, h={self.p.get('h')[i]:.4g}, root bracket "
                f"[{self.h_lo.to_numpy()[i]:.6g}, {self.h_hi.to_numpy()[i]:.6g}], {left} particles unconverged)"
            )

    @property
    def n_capped(self) -> int:
        """Particles whose smoothing length sits at the cap h_max (for the run summary)."""
        return int(np.count_nonzero(self.p.get("h") >= self.h_max)) if np.isfinite(self.h_max) else 0

    # ------------------------------------------------------------------ state
    @ti.kernel
    def compute_state(self, n: ti.i32):
        """Pressure, sound speed and P/(Omega rho^2) from the EOS, and the Balsara factor (u first set from the
        density at ``fixed_temperature``, when that relaxation is on)."""
        for i in range(n):
            mat = 0
            if ti.static(self.use_mat):
                mat = self.p.mat[i]
            if ti.static(self.set_u_from_temperature):
                self.p.u[i] = self.eos.energy_at_temperature(self.p.rho[i], self.fixed_temperature, mat)
            P, c = self.eos.pressure_soundspeed(self.p.rho[i], self.p.u[i], mat)
            self.p.P[i] = P
            self.p.cs[i] = c
            self.p.pterm[i] = P / (self.p.omega[i] * self.p.rho[i] * self.p.rho[i])
            f = 1.0
            if ti.static(self.use_balsara):
                dv = ti.abs(self.p.divv[i])
                f = dv / (dv + self.p.curlv[i] + 1e-4 * c / self.p.h[i] + 1e-30)
            self.p.balsara[i] = f

    # ----------------------------------------------------------------- forces
    @ti.func
    def in_support(self, i, j, r2):
        """Whether a pair at squared distance r2 has SPH terms: r_ij < H max(h_i, h_j)."""
        return r2 < (self.support * ti.max(self.p.h[i], self.p.h[j])) ** 2

    @ti.func
    def pair_force(self, i, j, dx, r2):
        """The pair (i, j)'s terms of particle i's equations, ``[dv_i/dt (dim), du_i/dt, v_sig]``, for
        ``dx = x_i - x_j``, r2 = |dx|^2 > 0 and the pair :meth:`in_support`. The momentum term is
        antisymmetric: m_i dv_i/dt = -m_j dv_j/dt to round-off."""
        out = ti.Vector([0.0] * (self.dim + 2))
        hi = self.p.h[i]
        hj = self.p.h[j]
        r = ti.sqrt(r2)
        er = dx * (1.0 / r)
        dwi = self.kernel.dw_dr_ih(r, 1.0 / hi)
        dwj = self.kernel.dw_dr_ih(r, 1.0 / hj)
        Ai = self.p.pterm[i]
        Aj = self.p.pterm[j]
        mj = self.p.m[j]
        vij = self.p.v[i] - self.p.v[j]
        vr = vij.dot(er)
        fa = Ai * dwi + Aj * dwj
        du = Ai * dwi * vr
        if ti.static(self.use_viscosity):  # only approaching pairs (v_ij . r_ij < 0): mu = 0 otherwise
            hij = 0.5 * (hi + hj)
            mu = hij * ti.min(vr, 0.0) * r / (r * r + self.eta2 * hij * hij)
            cbar = 0.5 * (self.p.cs[i] + self.p.cs[j])
            rhobar = 0.5 * (self.p.rho[i] + self.p.rho[j])
            Pi = (-self.alpha * cbar * mu + self.beta * mu * mu) / rhobar
            Pi *= 0.5 * (self.p.balsara[i] + self.p.balsara[j])
            dwbar = 0.5 * (dwi + dwj)
            fa += Pi * dwbar
            du += 0.5 * Pi * dwbar * vr
            if ti.static(not self.signal_velocity):
                out[self.dim + 1] = -mu
        if ti.static(self.signal_velocity):
            out[self.dim + 1] = self.p.cs[i] + self.p.cs[j] - SIGNAL_BETA * ti.min(vr, 0.0)
        for k in ti.static(range(self.dim)):
            out[k] = -mj * fa * er[k]
        out[self.dim] = mj * du
        return out

    @ti.func
    def _force_work(self, i, j, dx, acc: ti.template()):
        # branch-free: every pair's terms are formed and those of j = i or beyond the support weighted by 0.
        # acc = (sums of dv/dt and du/dt, max of v_sig as bits): v_sig terms are >= 0, so their maximum is
        # that of their IEEE bit patterns read as integers, a reduction LLVM vectorises (a floating-point
        # max would need no-NaN fast-math, which Taichi does not set); the loop then runs 4 pairs at a time.
        r2 = dx.dot(dx)
        keep = (r2 > 0.0) & self.in_support(i, j, r2)
        f = self.pair_force(i, j, dx, ti.select(keep, r2, 1.0))
        w = ti.select(keep, 1.0, 0.0)
        for k in ti.static(range(self.dim + 1)):
            acc[0][k] += w * f[k]
        acc[1][0] = ti.max(acc[1][0], ti.bit_cast(w * f[self.dim + 1], self.bits))

    def compute_forces(self, n: int) -> None:
        """Set a (hydro part) and du/dt; vsig for the Courant condition (:meth:`courant_dt`; of the
        active particles only, with individual time steps). After :meth:`compute_density` at the
        same positions (its neighbour list)."""
        self._forces(n, self.grid_fallback)

    @ti.kernel
    def _forces(self, n: ti.i32, grid_fallback: ti.template()):
        for i in range(n):
            go = 1
            if ti.static(self.masked):
                go = self.p.active[i]
            if go:
                acc = ti.Vector([0.0] * (self.dim + 1))
                vsig = ti.Vector([0], self.bits)  # passed with acc, not assigned: a Taichi assignment copies
                self.each_pair(i, self._force_work, (acc, vsig), grid_fallback, True)
                for k in ti.static(range(self.dim)):
                    self.p.a[i][k] = acc[k]
                self.p.dudt[i] = acc[self.dim]
                if ti.static(self.hold_energy):
                    self.p.dudt[i] = 0.0
                self.p.vsig[i] = ti.bit_cast(vsig[0], self.real)

    def rates(self, n: int) -> None:
        """Density, EOS and forces at the current positions, velocities and energies."""
        self.compute_density(n)
        self.compute_state(n)
        self.compute_forces(n)

    # ------------------------------------------------------------- time step
    @ti.func
    def courant_dt(self, i, courant):
        """The hydro time-step limit of particle i.

        Monaghan (1992, ARA&A 30, 543, sec. 10.3), vsig = max_j |mu_ij| (of the viscosity):
        dt = C h / (c + 1.2 (alpha c + beta max|mu|)). Signal velocity (SWIFT's CFL condition,
        Schaller et al. 2024, MNRAS 530, 2378; v_sig of Price 2012, JCP 231, 759, eq. 103 with
        beta = 3): dt = 2 C H / vsig, vsig = max_j (c_i + c_j - 3 min(0, v_ij . r_ij / r_ij)),
        H = support x h the kernel's support radius."""
        if ti.static(self.signal_velocity):
            return 2.0 * courant * self.support * self.p.h[i] / (self.p.vsig[i] + 1e-30)
        c = self.p.cs[i]
        return courant * self.p.h[i] / (c + 1.2 * (self.alpha * c + self.beta * self.p.vsig[i]) + 1e-30)

    @ti.func
    def predict_h(self, i, dt):
        """Drift h with dh/dt = h div v / d (continuity equation and h ~ rho^(-1/d)); fixed h: none."""
        if ti.static(not self.fixed_h):
            self.p.h[i] = ti.min(self.p.h[i] * ti.exp(dt * self.p.divv[i] / self.dim), self.h_max)

    @ti.func
    def predict_density(self, i, dt):
        """Drift h and rho of a particle whose density is not recomputed (an inactive neighbour):
        d rho/dt = -rho div v (continuity), h as :meth:`predict_h`."""
        self.predict_h(i, dt)
        self.p.rho[i] *= ti.exp(-dt * self.p.divv[i])
