"""Leapfrog kick-drift-kick with individual, hierarchical power-of-two time steps ("time bins").

The scheme of Gadget-2 (Springel 2005, MNRAS 364, 1105, sec. 4) and SWIFT (Schaller et al.
2024, MNRAS 530, 2378, sec. 6.1). Time runs in *blocks* of length Delta, each cut into
2^K_MAX ticks; particle i takes steps of Delta / 2^k_i (its bin k_i), the largest power-of-two
fraction of Delta below its own Courant and acceleration limits (System.timestep); Delta is the
largest particle limit, at most the time to the next output and, with gravity, at most every
particle's acceleration limit with its gravity alone (below). (Delta as the smallest limit times a
power of two, so the finest bin fits it exactly, made shorter blocks and cost more updates.) A step
starts only at a tick that is a multiple of its length, so the bins stay synchronised and every
particle ends the block together (outputs fall on block ends: Delta <= the time to the next one).

The forces are split in two, as a multiple-time-step integrator splits them (RESPA: Tuckerman,
Berne & Martyna 1992, J. Chem. Phys. 97, 1990; Gadget-2's long-range force on its own, longer step:
Springel 2005, sec. 4):

* *far gravity* (all gravity less the near pairs' share, which tapers to 0 at the hydro support) is
  kicked on the block: half-kicks a_far Delta / 2 of every particle at the block's start and end,
  from one direct sum over all particles there. Every particle is kicked at the same time with its
  pairwise, central forces, so far gravity conserves momentum and angular momentum exactly, and a
  sub-step inside the block computes no gravity (a_far is frozen for the block);
* *inner forces* (hydro and near gravity) are kicked at each particle's own steps.

One call of :meth:`step` advances to the next tick at which some particle's step ends:

* drift: every particle, x += v^{1/2} delta; v, u, h, rho of every particle are predicted
  (v += a delta with a the inner forces plus the block's far gravity, u += du/dt delta, h and rho by
  div v), so inactive neighbours are seen at the current time;
* the *active* particles (their step ends now) get density, EOS and hydro forces; at the block's end
  (every particle active) gravity too; the others keep a, du/dt; new bins;
* kicks. Each active particle gets the classic per-particle KDK kicks of its inner forces, closing and
  opening half-kicks L/2 (L its step; Phantom's KDK, Price et al. 2018 eqs. 68-71, per particle), so a
  particle moves with the balance of its forces. On top of that, the pairs within the hydro support
  (hydro terms and the near part of gravity) are accounted as *pairs*: a pair (i, j) has an event
  whenever one of the two is active, and at each event both members are owed the pair's terms times
  the same weights, (t - t_prev)/2 closing and (t_next - t)/2 opening (t_prev the later of the two
  steps' starts, t_next the earlier of their ends). A particle is paid what it is owed at the end of
  its own step, less what its classic kicks already gave it, and moved by the displacement those kicks
  would have made since they were owed. So by the end of every step each particle has received exactly
  its pairs' impulses, each pair equal and opposite; the classic scheme loses momentum and angular
  momentum through the pairs whose members are kicked at different times. Paying immediately instead
  (the textbook pair scheme) splits a planet's balanced forces in time and drifts its energy (benz1986:
  1.1e-2 over 24 h against 1.5e-3).

  Where a particle is paid late, its impulses count for angular momentum where the owed kicks would
  have put it: at x + s, s its *shift*, the displacement its owed kicks have made so far (paid at its
  step's end, s = dx_owed - dv_owed (t_end - t)). So a pair's terms, central, are formed at the
  members' positions and turned to act along the separation of x + s (their magnitude kept): each
  impulse is then along the line between the two places it counts at, and the near forces conserve
  angular momentum to round-off as well (benz1986, 24 h: 5e-8 against 4.5e-4 with the terms along
  x_i - x_j, at no cost in energy: 4.7e-4). Drifting the particles by their shifts instead moves them
  with the pair timing and drifts the energy as paying immediately does (6.5e-3).
* at a block's end, the closing kicks, then the next block's start in the same call (its length, every
  particle's bin, the limiter and the opening kicks), from this step's neighbour lists, which hold every
  pair at the block start's x and h (its forces'). A block that ends at an output (the caller's time
  limit) starts the next at the next call instead, which knows the time to the next output and lists
  anew, as the run's first block does (``started``, in a checkpoint, says which).

The particle's velocity ``v`` is kept at its time (far gravity acted for the time since the block's
start); the kicks carry the velocity with the block's far opening kick (``v_half`` during a step).

Time-step limiter: a particle's step is at most ``Physics.timestep_limiter`` = 2^l (default 4, l = 2)
times its neighbours' (Saitoh & Makino 2009, ApJ 697, L99): a new bin is no coarser than the finest
neighbour's minus l, and an inactive neighbour more than l bins coarser than an active particle is
woken (Durier & Dalla Vecchia 2012, MNRAS 419, 465): its step is cut to end when the active one's
next step ends. A woken particle's classic kick and drift are corrected to the shortened step when it
ends (the near pairs' share is owed back: their impulses are paid in full). Their last opening
impulses assumed the planned interval: at the wake-up, every pair whose next event moves earlier gives
back the excess (the pair's terms now times half the ticks cut), on both members alike.

With every particle in bin 0 this is the global KDK step (to round-off). Momentum and angular momentum
are conserved to round-off (with gravity in f64: in mixed precision to its float32 pair forces); energy,
momentum and angular momentum are measured as in every run.
"""
import math

import numpy as np
import taichi as ti

from ..errors import RunFailure
from .leapfrog import Leapfrog

K_MAX = 24  # ticks per block = 2^K_MAX (bins 0 .. K_MAX)
HEADROOM = 8  # a block is at most 2^(K_MAX - HEADROOM) of the smallest step at its start


@ti.data_oriented
class LeapfrogBins(Leapfrog):
    name = "leapfrog"
    order = 2
    timestep = "individual"

    def __init__(self, system):
        super().__init__(system)
        system.use_active_set()
        self.limiter_bins = int(math.log2(system.physics.timestep_limiter))  # read when the kernels compile
        self.p.require("time_bin", "bin_new", "tick_start", "tick_end", "dt_i", "dv_owed", "dx_owed")
        if self.energy:
            self.p.require("du_owed")
        self.gravity = system.gravity_on
        d = system.dim
        self._pair_sums = ti.Vector.field(3 * d + 2, ti.f64, system.p.capacity)  # one step's pair kicks (see _pair_kicks)
        self._beside = ti.field(ti.i32, system.p.capacity)  # 1: an inactive particle with a pair event now
        self._end_before = ti.field(ti.i32, system.p.capacity)  # tick_end before this tick's wake-ups
        self._shift = ti.Vector.field(d, ti.f64, system.p.capacity)  # displacement its owed kicks made so far
        self.tick = 0  # ticks of the current block done; 0: at a block boundary (synchronised)
        self.started = False  # at tick 0: whether the block has started (its bins set, its opening kicks made)
        self.block = 0.0  # the current block's length Delta (time units)
        self.block_to_output = False
        self.substeps = 0
        self.blocks = 0  # blocks ended: with gravity, the all-particle gravity sums
        self._tick_min = ti.field(ti.i32, ())
        # particle updates per bin, summed over the sub-steps on the device (read by counters and state);
        # [K_MAX + 1]: steps cut short by the limiter
        self._bin_updates = ti.field(ti.i64, K_MAX + 2)
        self._deepest = ti.field(ti.i32, ())
        self._limit_min = ti.field(ti.f64, ())

    # ---------------------------------------------------------------- kernels
    @ti.func
    def _bin_for(self, dt, block):
        """The coarsest bin whose step block / 2^k fits in dt."""
        k = 0
        if dt < block:
            k = ti.cast(ti.ceil(ti.log(block / dt) / ti.log(2.0) - 1e-12), ti.i32)
            while k < K_MAX and block / (1 << k) > dt:  # round-off of the logarithm
                k += 1
        return ti.min(ti.max(k, 0), K_MAX)

    @ti.kernel
    def _own_bins(self, n: ti.i32, block: ti.f64, tick: ti.i32, start: ti.i32):
        """bin_new of the active particles (all at a block start) from their own limits, no coarser than
        the tick allows (a step starts at a multiple of its length)."""
        for i in range(n):
            if start:
                self.p.active[i] = 1
            if self.p.active[i]:
                k = self._bin_for(ti.cast(self.p.dt_i[i], ti.f64), block)
                while k < K_MAX and tick % (1 << (K_MAX - k)) != 0:
                    k += 1
                self.p.bin_new[i] = k

    @ti.func
    def _limit_work(self, i, j, dx, acc: ti.template()):
        if j != i and self.system.hydro.in_support(i, j, dx.dot(dx)):
            kj = self.p.time_bin[j]
            if self.p.active[j]:
                kj = self.p.bin_new[j]
            acc[0] = ti.max(acc[0], kj)
            if not self.p.active[j]:
                self._beside[j] = 1  # the pair has an event now: j is kicked too
                if kj < acc[1] - self.limiter_bins:  # too coarse beside i: wake it
                    ti.atomic_min(self.p.tick_end[j], ti.cast(acc[2], ti.i32))

    @ti.kernel
    def _limit(self, n: ti.i32, tick: ti.i32, grid_fallback: ti.template()):
        """Final bins of the active particles (limiter) and wake-ups of their inactive neighbours (from the
        active particles' neighbour lists)."""
        for i in range(n):
            if self.p.active[i]:
                k = self.p.bin_new[i]
                wake_at = tick + (1 << (K_MAX - k))  # the end of i's new step (before the limiter)
                acc = ti.Vector([0, k, wake_at], ti.i64)
                self.system.hydro.each_pair(i, self._limit_work, acc, grid_fallback, True)
                self.p.time_bin[i] = ti.min(ti.max(k, ti.cast(acc[0], ti.i32) - self.limiter_bins), K_MAX)

    @ti.func
    def _mark_work(self, i, j, dx, acc: ti.template()):
        if self.system.hydro.in_support(i, j, dx.dot(dx)):
            self._beside[j] = 1

    @ti.kernel
    def _mark_woken(self, n: ti.i32):
        """Give the particles woken now, and their neighbours, a pair event (their pairs' excess)."""
        for i in range(n):
            if self.p.tick_end[i] < self._end_before[i] and not self.p.active[i]:
                acc = ti.Vector([0])
                self.system.grid.for_each_neighbour(i, self.p.x[i], self.system.hydro.support * self.p.h[i],
                                                    self._mark_work, acc)

    @ti.kernel
    def _set_ends(self, n: ti.i32, tick: ti.i32):
        """The end of each active particle's new step."""
        for i in range(n):
            if self.p.active[i]:
                self.p.tick_end[i] = tick + (1 << (K_MAX - self.p.time_bin[i]))

    @ti.func
    def _pair_terms(self, i, j, dx, r2, acc: ti.template(), weight):
        """The pair (i, j)'s terms of i, ``[dv/dt (d), du/dt]`` (hydro and the near part of gravity, for r2 > 0
        in the support), and ``weight`` times the near gravity added to its sum in ``acc`` (see _pair_kick_work)."""
        d = ti.static(self.system.dim)
        f = self.system.hydro.pair_force(i, j, dx, r2)
        r = ti.sqrt(ti.cast(r2, ti.f64))
        ir = 1.0 / r
        # the terms act along the pair's separation with the owed displacements (the ideal one)
        dxe = ti.cast(dx, ti.f64) + self._shift[i] - self._shift[j]
        er = dxe * ti.rsqrt(ti.max(dxe.dot(dxe), 1e-24 * r * r))
        along = ti.f64(0.0)  # the terms' component along dx (they are central)
        for k in ti.static(range(d)):
            along += ti.cast(f[k], ti.f64) * ti.cast(dx[k], ti.f64)
        along *= ir
        if ti.static(self.gravity):
            hi = ti.cast(self.p.h[i], ti.f64)
            hj = ti.cast(self.p.h[j], ti.f64)
            g, _ = self.system.gravity.softening.pair(r, ir, 2.0 / (hi + hj), ti.f64)
            q = r / (self.system.hydro.support * ti.max(hi, hj))  # the near share tapers to 0 at the support
            w = -self.system.gravity.G * ti.cast(self.p.m[j], ti.f64) * g * (1.0 - q * q * (3.0 - 2.0 * q))
            along += w * r
            for k in ti.static(range(d)):
                acc[2 * d + 2 + k] += weight * w * r * er[k]
        for k in ti.static(range(d)):
            f[k] = ti.cast(along * er[k], self.p.real)
        return f

    @ti.func
    def _add_pair_kick(self, f, wc, wo, acc: ti.template()):
        d = ti.static(self.system.dim)
        for k in ti.static(range(d)):
            acc[k] += wc * f[k]
            acc[d + 1 + k] += wo * f[k]
        acc[d] += wc * f[d]
        acc[2 * d + 1] += wo * f[d]

    @ti.func
    def _pair_kick_work(self, i, j, dx, acc: ti.template()):
        """Pair (i, j)'s kick of i in ticks, acc = [closing dv (d), du, opening dv (d), du, near gravity (d),
        tick]: the pairs within the hydro support, gravity's included (see _apply_kicks). A pair with no
        event but cut short by a wake-up gives back its last opening kick's excess (with today's terms)."""
        d = ti.static(self.system.dim)
        event = self.p.active[i] or self.p.active[j]
        excess = 0  # ticks by which a wake-up cut the interval the pair's last opening kick assumed
        if not event:
            excess = (ti.min(self._end_before[i], self._end_before[j])
                      - ti.min(self.p.tick_end[i], self.p.tick_end[j]))
        r2 = dx.dot(dx)
        if (event or excess > 0) and r2 > 0.0 and self.system.hydro.in_support(i, j, r2):
            f = self._pair_terms(i, j, dx, r2, acc, 1.0)
            tick = ti.cast(acc[3 * d + 2], ti.i32)
            wc = ti.f64(0.0)
            wo = ti.f64(0.0)
            if event:
                wc = 0.5 * ti.cast(tick - ti.max(self.p.tick_start[i], self.p.tick_start[j]), ti.f64)
                wo = 0.5 * ti.cast(ti.min(self.p.tick_end[i], self.p.tick_end[j]) - tick, ti.f64)
            wc -= 0.5 * ti.cast(excess, ti.f64)
            self._add_pair_kick(f, wc, wo, acc)

    @ti.func
    def _active_pair_kick_work(self, i, j, dx, acc: ti.template()):
        """:meth:`_pair_kick_work` for an active i (every pair has an event, none an excess), branch-free
        for its listed neighbours: every pair's terms are formed and those of j = i or beyond the
        support weighted by 0, so the loop vectorises."""
        d = ti.static(self.system.dim)
        r2 = dx.dot(dx)
        keep = (r2 > 0.0) & self.system.hydro.in_support(i, j, r2)
        w = ti.select(keep, 1.0, 0.0)
        f = self._pair_terms(i, j, dx, ti.select(keep, r2, 1.0), acc, w)
        tick = ti.cast(acc[3 * d + 2], ti.i32)
        wc = w * 0.5 * ti.cast(tick - ti.max(self.p.tick_start[i], self.p.tick_start[j]), ti.f64)
        wo = w * 0.5 * ti.cast(ti.min(self.p.tick_end[i], self.p.tick_end[j]) - tick, ti.f64)
        self._add_pair_kick(f, wc, wo, acc)

    @ti.kernel
    def _pair_kicks(self, n: ti.i32, tick: ti.i32, listed: ti.template(), grid_fallback: ti.template()):
        """Sum the pair kicks of every particle with an event now (active, or beside one). ``listed``: the
        active particles' pairs are read from their neighbour lists (built at the current x and h;
        ``grid_fallback`` as the forces'), the others' from the grid; without, all from the grid (the
        previous kernel, kept as tools/bench.py's baseline)."""
        d = ti.static(self.system.dim)
        for i in range(n):
            if self.p.active[i] or self._beside[i]:
                acc = ti.Vector([0.0] * (3 * d + 3))
                acc[3 * d + 2] = ti.cast(tick, ti.f64)
                from_list = 0
                if ti.static(listed):
                    from_list = self.p.active[i]
                if from_list:
                    self.system.hydro.each_pair(i, self._active_pair_kick_work, acc, grid_fallback, True)
                else:
                    self.system.grid.for_each_neighbour(i, self.p.x[i], self.system.hydro.support * self.p.h[i],
                                                        self._pair_kick_work, acc)
                for k in ti.static(range(3 * d + 2)):
                    self._pair_sums[i][k] = acc[k]

    @ti.kernel
    def _apply_kicks(self, n: ti.i32, tick: ti.i32, close_dt: ti.f64, open_dt: ti.f64):
        """Closing and opening kicks (tick lengths close_dt, open_dt: the block's, or 0 for none): the
        pair kicks of :meth:`_pair_kicks`, the classic kicks of the active particles' inner forces (their
        new steps start now) and, at the block's start and end, every particle's far-gravity kick."""
        d = ti.static(self.system.dim)
        for i in range(n):
            active = self.p.active[i]
            if active or self._beside[i]:
                k = self._pair_sums[i]
                dv_c = ti.Vector.zero(ti.f64, d)
                dv_o = ti.Vector.zero(ti.f64, d)
                for c in ti.static(range(d)):
                    dv_c[c] = k[c] * close_dt
                    dv_o[c] = k[d + 1 + c] * open_dt
                if active:
                    a = ti.cast(self.p.a[i], ti.f64)
                    g = ti.Vector.zero(ti.f64, d)  # a_grav: all gravity at a block's boundary, else the block's far part
                    near = ti.Vector.zero(ti.f64, d)
                    if ti.static(self.gravity):
                        g = ti.cast(self.p.a_grav[i], ti.f64)
                        for c in ti.static(range(d)):
                            near[c] = k[2 * d + 2 + c]
                    inner = a - g + near  # hydro and near gravity: kicked at the particle's own steps
                    far = g - near  # (at a block's boundary) gravity beyond the near pairs: kicked on the block
                    tick_dt = ti.max(close_dt, open_dt)
                    half_block = 0.5 * (1 << K_MAX) * tick_dt
                    since = tick * tick_dt  # time since the block's start
                    half_o = 0.5 * (self.p.tick_end[i] - tick) * open_dt
                    if tick == (1 << K_MAX):  # the block's end: the far kick closes with the far gravity now
                        self.p.v[i] = self.p.v_half[i] + dv_c + self.p.dv_owed[i] + half_block * far
                        if ti.static(self.energy):
                            self.p.u[i] = self.p.u_half[i] + k[d] * close_dt + self.p.du_owed[i]
                    else:  # (the block's end keeps a and a_grav: the next block's start reads them)
                        v_kdk = self.p.v[i]  # the velocity the kicks carry: with the far opening kick
                        if tick == 0:  # the far opening kick, and the far gravity frozen for the block
                            g = far
                            v_kdk += half_block * far
                        else:
                            v_kdk = self.p.v_half[i] + dv_c + self.p.dv_owed[i]
                            if ti.static(self.energy):
                                self.p.u[i] = self.p.u_half[i] + k[d] * close_dt + self.p.du_owed[i]
                        self.p.v[i] = v_kdk - (half_block - since) * g  # the velocity now: far gravity acted for `since`
                        self.p.v_half[i] = v_kdk + half_o * inner  # the classic opening kick: L_new / 2
                        self.p.a[i] = ti.cast(inner + g, self.p.real)  # the drift's predictions see every force
                        if ti.static(self.gravity):
                            self.p.a_grav[i] = ti.cast(g, self.p.real)
                    self.p.dv_owed[i] = dv_o - half_o * inner  # the pairs' own opening, less what was paid
                    self.p.dx_owed[i] = self.p.dv_owed[i] * ((self.p.tick_end[i] - tick) * open_dt)
                    if ti.static(self.energy):
                        self.p.u_half[i] = self.p.u[i] + half_o * self.p.dudt[i]
                        self.p.du_owed[i] = k[2 * d + 1] * open_dt - half_o * self.p.dudt[i]
                    self.p.tick_start[i] = tick
                else:  # a pair event mid-step: owed, paid at the step's end
                    if self.p.tick_end[i] < self._end_before[i]:  # woken now: the owed kicks act for less time
                        self.p.dx_owed[i] -= self.p.dv_owed[i] * ((self._end_before[i] - self.p.tick_end[i]) * close_dt)
                    self.p.dv_owed[i] += dv_c + dv_o
                    self.p.dx_owed[i] += (dv_c + dv_o) * ((self.p.tick_end[i] - tick) * close_dt)
                    if ti.static(self.energy):
                        self.p.du_owed[i] += k[d] * close_dt + k[2 * d + 1] * open_dt

    def _kick_pairs(self, n: int, tick: int, close_dt: float, open_dt: float) -> None:
        """Pair and classic kicks (see :meth:`_apply_kicks`), the active particles' pairs read from their
        neighbour lists (the forces', or at a block's start listed anew)."""
        self._pair_kicks(n, tick, True, self.system.hydro.grid_fallback)
        self._apply_kicks(n, tick, close_dt, open_dt)

    @ti.kernel
    def _next_tick(self, n: ti.i32) -> ti.i32:
        self._tick_min[None] = 1 << K_MAX
        for i in range(n):
            ti.atomic_min(self._tick_min[None], self.p.tick_end[i])
        return self._tick_min[None]

    @ti.kernel
    def _drift(self, n: ti.i32, tick_next: ti.i32, delta: ti.f64, tick_dt: ti.f64):
        """Drift all by delta; flag the particles whose step ends at tick_next and count them per bin;
        correct the classic kick and drift of a woken particle to its shortened step (its pairs are
        corrected in :meth:`_pair_kicks`)."""
        for i in range(n):
            self.p.x[i] += delta * self.p.v_half[i]
            self.p.v[i] += delta * self.p.a[i]
            if ti.static(self.energy):
                self.p.u[i] += delta * self.p.dudt[i]
            self.system.hydro.predict_density(i, delta)
            self._beside[i] = 0
            self._end_before[i] = self.p.tick_end[i]
            ends = self.p.tick_end[i] == tick_next
            self.p.active[i] = ti.select(ends, 1, 0)
            self._shift[i] = ti.cast(self.p.dx_owed[i] - self.p.dv_owed[i] * ((self.p.tick_end[i] - tick_next) * tick_dt), ti.f64)
            if ends:
                ti.atomic_add(self._bin_updates[self.p.time_bin[i]], 1)
                planned = 1 << (K_MAX - self.p.time_bin[i])
                done = tick_next - self.p.tick_start[i]
                if done < planned:  # woken: the opening kick assumed the planned step
                    ti.atomic_add(self._bin_updates[K_MAX + 1], 1)
                    cut = 0.5 * (planned - done) * tick_dt
                    inner = self.p.a[i]  # the classic kick's forces; owed back (their pairs are paid in full)
                    if ti.static(self.gravity):
                        inner -= self.p.a_grav[i]
                    self.p.v_half[i] -= cut * inner
                    self.p.x[i] -= (cut * done * tick_dt) * inner
                    self.p.dv_owed[i] += cut * inner
                    self.p.dx_owed[i] += (cut * done * tick_dt) * inner
                    if ti.static(self.energy):
                        self.p.u_half[i] -= cut * self.p.dudt[i]
                        self.p.du_owed[i] += cut * self.p.dudt[i]
                self.p.x[i] += self.p.dx_owed[i]  # where the owed kicks would have taken it
                self.p.dx_owed[i] = ti.Vector.zero(self.p.real, self.system.dim)
                self._shift[i] = ti.Vector.zero(ti.f64, self.system.dim)

    @ti.kernel
    def _gravity_limit(self, n: ti.i32, accel: ti.f64) -> ti.f64:
        """min over particles of accel sqrt(h / |a_grav|) (a_grav: all gravity, at a block's boundary)."""
        self._limit_min[None] = 1e30
        for i in range(n):
            g = ti.cast(self.p.a_grav[i], ti.f64).norm()
            ti.atomic_min(self._limit_min[None], accel * ti.sqrt(ti.cast(self.p.h[i], ti.f64) / (g + 1e-30)))
        return self._limit_min[None]

    @ti.kernel
    def _deepest_bin(self, n: ti.i32) -> ti.i32:
        self._deepest[None] = 0
        for i in range(n):
            ti.atomic_max(self._deepest[None], self.p.time_bin[i])
        return self._deepest[None]

    # ------------------------------------------------------------------- host
    def _start_block(self, dt_max: float, relist: bool) -> None:
        """Start a block of at most ``dt_max``: its length, every particle's bin, the limiter and the opening
        kicks. ``relist``: list the neighbours anew at the current x and h; else the lists of the last
        rates (at the same x and h: the block's end just before) are read."""
        dt_i = self.p.get("dt_i").astype(np.float64)
        dt_lo, dt_hi = float(dt_i.min()), float(dt_i.max())
        if not (dt_lo > 0 and math.isfinite(dt_lo) and dt_max > 0):
            raise RunFailure(f"no usable time step: particle limits {dt_lo:.3e} .. {dt_hi:.3e}, time left {dt_max:.3e}")
        block = min(dt_max, self.system.physics.dt_max, dt_hi, dt_lo * 2.0 ** (K_MAX - HEADROOM))
        if self.gravity:  # the far kicks' step: every particle's acceleration limit with its gravity alone
            block = min(block, float(self._gravity_limit(self.system.n, self.system.physics.accel_factor)))
        self.block = block
        self.block_to_output = block == dt_max  # its end is the caller's time limit (an output)
        n = self.system.n
        self._own_bins(n, block, 0, 1)  # every particle active
        if relist:
            self.system.hydro.list_pairs(n)  # the limiter's and the pair kicks' neighbours at the current x and h
        self._limit(n, 0, self.system.hydro.grid_fallback)
        self._set_ends(n, 0)
        self._kick_pairs(n, 0, 0.0, block / 2.0 ** K_MAX)  # opening kicks only
        self.started = True

    def step(self, dt_max: float) -> float:
        n = self.system.n
        if self.tick == 0 and not self.started:  # the run's first block, or one after an output
            self._start_block(dt_max, relist=True)
        tick_dt = self.block / 2.0 ** K_MAX
        nxt = int(self._next_tick(n))
        delta = (nxt - self.tick) * tick_dt
        self._drift(n, nxt, delta, tick_dt)
        ends = nxt == 1 << K_MAX  # all active; gravity only then (inside a block the far part is frozen)
        self.system.rates(potential=ends and self.block_to_output, gravity=ends)
        self.substeps += 1
        self.accepted += 1
        self.system.timestep()  # every particle's own limit, dt_i
        if ends:  # the block's end: all synchronised
            self._kick_pairs(n, nxt, tick_dt, 0.0)
            self.tick = 0
            self.blocks += 1
            self.started = False
            if self.block_to_output:  # the exact time left, not the sum of the sub-steps' round-off; the
                delta = dt_max  # next block starts at the next call, which knows the time to the next output
            elif dt_max - delta > 1e-6 * self.block:  # the next block starts now, reading this step's lists
                self._start_block(dt_max - delta, relist=False)
        else:
            self.tick = nxt
            self._own_bins(n, self.block, nxt, 0)
            self._limit(n, nxt, self.system.hydro.grid_fallback)
            self._mark_woken(n)
            self._set_ends(n, nxt)
            self._kick_pairs(n, nxt, tick_dt, tick_dt)
        self.dt_next = self.block / 2.0 ** int(self._deepest_bin(n))  # the smallest step in use
        return delta

    def start(self) -> None:
        self.p.active.fill(1)  # the first rates: every particle
        super().start()

    # -------------------------------------------------------------- counters
    @property
    def bin_updates(self) -> list[int]:
        """Particle updates per bin (active particles summed over the sub-steps)."""
        return [int(c) for c in self._bin_updates.to_numpy()[: K_MAX + 1]]

    @property
    def updates(self) -> int:
        return sum(self.bin_updates)

    @property
    def woken(self) -> int:
        """Steps cut short by the limiter."""
        return int(self._bin_updates[K_MAX + 1])

    def counters(self) -> dict:
        out = super().counters()
        n = self.system.n
        out.update({
            "timestep": "individual",
            "substeps": self.substeps,
            "blocks": self.blocks,
            "particle_updates": self.updates,
            "all_active_updates": n * self.substeps,
            "update_fraction": self.updates / (n * self.substeps) if self.substeps else None,
            "updates_per_bin": {str(k): c for k, c in enumerate(self.bin_updates) if c},
            "woken_by_limiter": self.woken,
        })
        return out

    def state(self) -> dict:
        return {**super().state(), "tick": self.tick, "started": self.started, "block": self.block,
                "block_to_output": self.block_to_output,
                "substeps": self.substeps, "blocks": self.blocks,
                "bin_updates": self.bin_updates, "woken": self.woken}

    def restore(self, state: dict) -> None:
        super().restore(state)
        self.tick = int(state["tick"])
        self.started = bool(state.get("started", False))
        self.block = float(state["block"])
        self.block_to_output = bool(state["block_to_output"])
        self.substeps = int(state["substeps"])
        self.blocks = int(state["blocks"])
        self._bin_updates.from_numpy(np.array([*state["bin_updates"], state["woken"]], dtype=np.int64))
