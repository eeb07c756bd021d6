"""Tree-free direct-summation self-gravity with kernel softening.

Every particle is a kernel-shaped mass (Benz 1986; docs/physics.md sec. 3), so

    a_i   = -G sum_{j != i} m_j  g(r_ij, h_ij) r_ij_vec,    r_ij_vec = x_i - x_j,
    pot_i =  G sum_{j != i} m_j  phi(r_ij, h_ij),

with ``g = accel_over_r`` and ``phi = potential`` of the chosen softening
(:mod:`taichi_sph.gravity.softening`) and the symmetrised smoothing length
h_ij = (h_i + h_j) / 2, so the pair force is antisymmetric (Newton's third law,
exactly so in ``f64`` mode, to f32 round-off in ``mixed`` mode).

Self-energy: ``pot`` is the potential of all *other* particles (j != i); a
particle's own field and self-energy are constants for fixed h and are not
included. E_pot = 1/2 sum_i m_i pot_i (:func:`potential_energy`) is the pair
interaction energy whose gradient is the force computed here (for fixed h).

How the O(N^2) sum is organised (the classic blocked n-body loop, e.g. Nyland,
Harris & Prins 2007, GPU Gems 3 ch. 31, with the tree codes' opening test
applied to whole blocks):

1. Sources are put in a spatial order (a stable counting sort by the Morton
   index of a coarse grid over the particles' bounding box) and copied into
   private structure-of-arrays buffers of the pair precision, in tiles of
   ``TILE`` consecutive particles, each with its bounding box and largest h,
   grouped in blocks of ``BLOCK_TILES`` tiles (positions as offsets from the
   block's centre).
2. For every target i and every tile: if the tile's box is farther from x_i
   than the softening's reach (``support`` * (h_i + h_max,tile) / 2), every
   pair in it is exactly Newtonian; consecutive such tiles of a block take one
   short loop (one reciprocal square root, no division), the others the
   softened loop (``pair``). Both loops are branch-free inside and vectorise
   on the CPU.
3. Each block's partial sum (512 pairs) is formed in the pair precision and
   added to a float64 accumulator per target.

Precision modes (``precision``):

* ``"f64"``: pair arithmetic in float64: the reference, exact to round-off.
* ``"mixed"``: pair arithmetic in float32 and float64 sums over tiles.
  Positions are differenced in float64 before the cast: a source is stored as
  its float32 offset o_j = x_j - c_b from its block's centre c_b, the target's
  offset d_ib = x_i - c_b is formed in float64 once per block, and the pair's
  separation is d_ib - o_j in float32. Its error is a few float32 ulps of the
  block's size (near pairs) or of r_ij itself (far blocks), however far the
  bodies are from the origin. Measured force error against the float64
  reference: tests/test_gravity.py and ``tools/bench.py --parts gravity``.

Momentum in mixed mode: float32 pair forces are antisymmetric only to float32
round-off, so the total gravitational force sum_i m_i a_i, exactly zero in
nature, comes out at ~1e-7 of the typical force and the centre of mass would
drift. When every particle is a target, the mean of that error, F / M, is
subtracted from every particle's gravitational acceleration (a deterministic
blocked float64 sum), which makes total momentum exact to float64 round-off
and changes each force by far less than its own float32 error.

Only a chosen set of targets can be computed (``targets``): the active
particles of individual time steps; every particle is still a source (no
momentum correction then: the set's forces do not sum to zero).
"""
# (no "from __future__ import annotations": Taichi 1.7 needs real annotation objects)

import numpy as np
import taichi as ti

from .. import backend
from ..reduce import BlockSum, prefix_sum, scan_blocks
from .base import GravitySolver
from .softening import get_softening

__all__ = ["DirectGravity", "PRECISIONS", "potential_energy", "direct_sum_numpy"]


@ti.kernel
def _potential_energy(m: ti.template(), pot: ti.template(), n: ti.i32) -> ti.f64:
    # E_pot = 1/2 sum_i m_i pot_i, accumulated in float64 whatever the field type.
    e = ti.f64(0.0)
    for i in range(n):
        e += ti.cast(m[i], ti.f64) * ti.cast(pot[i], ti.f64)
    return 0.5 * e


def potential_energy(m, pot, n: int) -> float:
    """E_pot = 1/2 sum_{i<n} m_i pot_i (pot from :meth:`DirectGravity.accumulate`), a Python float."""
    _check_n(n, m, pot)
    return float(_potential_energy(m, pot, int(n)))


def _check_n(n, *fields):
    for f in fields:
        if n > f.shape[0]:
            raise ValueError(f"n={n} exceeds a field of length {f.shape[0]}")
    if n < 0:
        raise ValueError(f"n={n} must be >= 0")



PRECISIONS = ("mixed", "f64")
TILE = 64  # sources per tile: the unit of the near/far test
BLOCK_TILES = 8  # tiles per block: sources are offsets from their block's centre; one f32 partial sum per block
_MORTON_BITS_MAX = 7  # at most 2^21 coarse cells


def _morton_bits(n: int) -> int:
    """Bits per axis of the coarse sort grid: about 8 particles per occupied cell of a compact body."""
    b = 1
    while 8 ** b * 8 < n and b < _MORTON_BITS_MAX:
        b += 1
    return b


@ti.func
def _spread_bits(v):
    """Morton helper: bit k of ``v`` moves to bit 3k (v < 2^7)."""
    r = 0
    for k in ti.static(range(_MORTON_BITS_MAX)):
        r |= ((v >> k) & 1) << (3 * k)
    return r


@ti.data_oriented
class DirectGravity(GravitySolver):
    """All-pairs softened self-gravity (the :class:`~taichi_sph.gravity.base.GravitySolver` interface).

    Parameters
    ----------
    G : float
        Gravitational constant in the run's internal units.
    softening : "cubic_spline" | "exponential"
        Mass distribution of a particle (docs/physics.md sec. 3): the M4 spline
        of support 2h (Hernquist & Katz 1989; Price & Monaghan 2007) or the
        Wood (1981) exponential kernel used by Benz (1986).
    dim : int
        Length of the position/acceleration vectors (1, 2 or 3). The law is
        always the 3D Newtonian one between 3D kernel-shaped masses; dim < 3
        means particles confined to a line or plane (a razor-thin disc).
    precision : "mixed" | "f64"
        Pair arithmetic (module docstring).
    capacity : int, optional
        Most particles ever passed; by default the length of the first ``x``.
    """

    def __init__(self, G: float, softening: str = "cubic_spline", dim: int = 3, precision: str = "mixed",
                 capacity: int | None = None):
        if not G > 0.0:
            raise ValueError(f"G={G}: must be positive")
        if dim not in (1, 2, 3):
            raise ValueError(f"dim={dim}: allowed values are 1, 2, 3")
        if precision not in PRECISIONS:
            raise ValueError(f"gravity_precision={precision!r}: allowed values are {', '.join(PRECISIONS)}")
        self.G = float(G)
        self.softening = get_softening(softening)
        self.dim = int(dim)
        self.precision = precision
        self.pair_type = ti.f32 if precision == "mixed" else ti.f64
        self.capacity = None
        if capacity is not None:
            self._allocate(int(capacity))

    @property
    def name(self) -> str:
        return self.softening.name

    def _allocate(self, capacity: int) -> None:
        T = self.pair_type
        self.capacity = capacity
        n_tiles = (capacity + TILE - 1) // TILE
        self.sx = [ti.field(T, capacity) for _ in range(3)]  # sorted sources: offsets from their block's centre
        self.sm = ti.field(T, capacity)
        self.sh = ti.field(T, capacity)
        self.order = ti.field(ti.i32, capacity)  # order[k]: the particle in sorted slot k
        self.key = ti.field(ti.i32, capacity)
        self.cell_start = ti.field(ti.i32, 8 ** _morton_bits(capacity) + 1)
        self._scan_partial = ti.field(ti.i32, scan_blocks(8 ** _morton_bits(capacity) + 1))
        self.box = ti.Vector.field(3, ti.f64, 2)  # bounding box of all particles: lower, upper
        self.tile_lo = ti.Vector.field(3, ti.f64, n_tiles)
        self.tile_hi = ti.Vector.field(3, ti.f64, n_tiles)
        self.tile_h = ti.field(ti.f64, n_tiles)
        self.block_c = ti.Vector.field(3, ti.f64, (n_tiles + BLOCK_TILES - 1) // BLOCK_TILES)
        if self.precision == "mixed":
            self.grav_acc = ti.Vector.field(4, ti.f64, capacity)  # this call's (a_x, a_y, a_z, m) (momentum fix)
            self.net = BlockSum(self, 4, capacity)

    def accumulate(self, x, m, h, acc, pot=None, n=None, targets=None, n_targets=None) -> None:
        """ADD the gravitational acceleration to ``acc`` and WRITE the potential to ``pot``.

        ``x``, ``acc``: ``ti.Vector.field(dim, real)``; ``m``, ``h``, ``pot``:
        ``ti.field(real)``; particles ``0 .. n-1`` are the sources (fields may be
        longer; n defaults to the field length). The targets are all of them,
        or the ``n_targets`` particle indices in the i32 field ``targets``;
        nothing else is written. ``pot[i]`` becomes the specific potential of
        particle i due to all others (no self term); ``pot=None`` skips it.
        """
        if n is None:
            n = x.shape[0]
        n = int(n)
        fields = (x, m, h, acc) + ((pot,) if pot is not None else ())
        _check_n(n, *fields)
        if x.n != self.dim or acc.n != self.dim:
            raise ValueError(f"x and acc must be {self.dim}-vector fields (got {x.n}, {acc.n})")
        if self.capacity is None:
            self._allocate(x.shape[0])
        if n > self.capacity:
            raise ValueError(f"n={n} exceeds this DirectGravity's capacity {self.capacity}")
        if n == 0:
            return
        bits = _morton_bits(n)
        self._sort_sources(x, m, h, n, bits)
        if targets is None:
            targets, n_targets = self.order, n  # all particles, in spatial order (cache-friendly)
        elif n_targets is None or not 0 <= int(n_targets) <= targets.shape[0]:
            raise ValueError(f"n_targets={n_targets}: give the number of indices in targets")
        if int(n_targets) == 0:
            return
        fix = self.precision == "mixed" and targets is self.order
        self._pairs(x, m, h, acc, pot if pot is not None else m, targets, int(n_targets), n, pot is not None, fix)
        if fix:
            self.net.run(n)
            self._remove_net_force(acc, n)

    def potential_energy(self, m, pot, n: int) -> float:
        """E_pot = 1/2 sum m_i pot_i (see :func:`potential_energy`)."""
        return potential_energy(m, pot, n)

    # ------------------------------------------------------------ source order
    @ti.kernel
    def _sort_sources(self, x: ti.template(), m: ti.template(), h: ti.template(), n: ti.i32, bits: ti.i32):
        """Sources in Morton order of cells of the bounding box (2^bits per side), their tile and block
        boxes, and their copies in the pair precision. One kernel (its loops run one after another):
        at small N each launch's host overhead, not the loops, is the cost."""
        # the bounding box
        self.box[0] = ti.Vector([1e300, 1e300, 1e300], ti.f64)
        self.box[1] = ti.Vector([-1e300, -1e300, -1e300], ti.f64)
        for i in range(n):
            for c in ti.static(range(self.dim)):
                ti.atomic_min(self.box[0][c], ti.cast(x[i][c], ti.f64))
                ti.atomic_max(self.box[1][c], ti.cast(x[i][c], ti.f64))
        # each particle's cell key, and the particles per cell
        side = 1 << bits
        n_cells = 1 << (3 * bits)
        for k in range(n_cells + 1):
            self.cell_start[k] = 0
        for i in range(n):
            key = 0
            for c in ti.static(range(self.dim)):
                lo = self.box[0][c]
                width = self.box[1][c] - lo
                cell = 0
                if width > 0.0:
                    cell = ti.min(ti.cast(ti.floor((ti.cast(x[i][c], ti.f64) - lo) / width * side), ti.i32), side - 1)
                key |= _spread_bits(cell) << c
            self.key[i] = key
            ti.atomic_add(self.cell_start[key + 1], 1)
        prefix_sum(self.cell_start, n_cells + 1, self._scan_partial)  # cell_start[k] = particles in cells < k
        # scatter: stable on the CPU (a serial pass: the same order every run, so sums are
        # bit-reproducible); on a GPU the order inside a cell follows the atomics
        if ti.static(backend.current().arch == "cpu"):
            ti.loop_config(serialize=True)
        for i in range(n):
            slot = ti.atomic_add(self.cell_start[self.key[i]], 1)
            self.order[slot] = i
        # tile boxes (and each tile's largest h), then block centres
        n_tiles = (n + TILE - 1) // TILE
        for t in range(n_tiles):
            lo = ti.Vector([1e300, 1e300, 1e300], ti.f64)
            hi = -lo
            hmax = ti.f64(0.0)
            for k in range(t * TILE, ti.min(n, (t + 1) * TILE)):
                i = self.order[k]
                for c in ti.static(range(self.dim)):
                    lo[c] = ti.min(lo[c], ti.cast(x[i][c], ti.f64))
                    hi[c] = ti.max(hi[c], ti.cast(x[i][c], ti.f64))
                hmax = ti.max(hmax, ti.cast(h[i], ti.f64))
            for c in ti.static(range(self.dim, 3)):
                lo[c] = 0.0
                hi[c] = 0.0
            self.tile_lo[t] = lo
            self.tile_hi[t] = hi
            self.tile_h[t] = hmax
        for b in range((n_tiles + BLOCK_TILES - 1) // BLOCK_TILES):
            lo = ti.Vector([1e300, 1e300, 1e300], ti.f64)
            hi = -lo
            for t in range(b * BLOCK_TILES, ti.min(n_tiles, (b + 1) * BLOCK_TILES)):
                lo = ti.min(lo, self.tile_lo[t])
                hi = ti.max(hi, self.tile_hi[t])
            self.block_c[b] = 0.5 * (lo + hi)
        # the sources in the pair precision, differenced from their block's centre in f64 first
        T = self.pair_type
        for k in range(n):
            i = self.order[k]
            centre = self.block_c[k // (TILE * BLOCK_TILES)]
            for c in ti.static(range(self.dim)):
                self.sx[c][k] = ti.cast(ti.cast(x[i][c], ti.f64) - centre[c], T)
            for c in ti.static(range(self.dim, 3)):
                self.sx[c][k] = T(0.0)
            self.sm[k] = ti.cast(m[i], T)
            self.sh[k] = ti.cast(h[i], T)

    # ------------------------------------------------------------- pair sums
    @ti.kernel
    def _pairs(self, x: ti.template(), m: ti.template(), h: ti.template(), acc: ti.template(), pot: ti.template(),
               targets: ti.template(), n_targets: ti.i32, n: ti.i32, with_pot: ti.template(), keep: ti.template()):
        T = self.pair_type
        reach = ti.static(0.5 * self.softening.support * (1.0 + 1e-6))  # margin for the pair precision
        n_tiles = (n + TILE - 1) // TILE
        ti.loop_config(block_dim=32)  # GPU threads per block; CPU chunk of targets
        for k in range(n_targets):
            i = targets[k]
            xi = ti.Vector([0.0, 0.0, 0.0], ti.f64)
            for c in ti.static(range(self.dim)):
                xi[c] = ti.cast(x[i][c], ti.f64)
            hi64 = ti.cast(h[i], ti.f64)
            hi = ti.cast(hi64, T)
            a = ti.Vector([0.0, 0.0, 0.0], ti.f64)
            p = ti.f64(0.0)
            n_blocks = (n_tiles + BLOCK_TILES - 1) // BLOCK_TILES
            for blk in range(n_blocks):
                dt = ti.cast(xi - self.block_c[blk], T)  # x_i - block centre, differenced in f64
                bx, by, bz, bp = T(0.0), T(0.0), T(0.0), T(0.0)
                t0 = blk * BLOCK_TILES
                t1 = ti.min(n_tiles, t0 + BLOCK_TILES)
                run_s, run_e = -1, -1  # a run of consecutive far tiles: one short loop
                for t in range(t0, t1 + 1):  # t1: a sentinel that ends the last run
                    far = False
                    if t < t1:
                        gap = ti.max(ti.max(self.tile_lo[t] - xi, xi - self.tile_hi[t]), 0.0)
                        r_far = reach * (hi64 + self.tile_h[t])
                        far = gap.dot(gap) > r_far * r_far
                    if far:
                        if run_s < 0:
                            run_s = t * TILE
                        run_e = ti.min(n, (t + 1) * TILE)
                    else:
                        if run_s >= 0:
                            for j in range(run_s, run_e):  # every pair Newtonian: r_ij > support * h_ij
                                dx = dt[0] - self.sx[0][j]
                                dy = dt[1] - self.sx[1][j]
                                dz = dt[2] - self.sx[2][j]
                                ir = ti.rsqrt(dx * dx + dy * dy + dz * dz)
                                mir = self.sm[j] * ir
                                w = mir * ir * ir
                                bx -= w * dx
                                by -= w * dy
                                bz -= w * dz
                                if ti.static(with_pot):
                                    bp -= mir
                            run_s = -1
                        if t < t1:
                            for j in range(t * TILE, ti.min(n, (t + 1) * TILE)):
                                dx = dt[0] - self.sx[0][j]
                                dy = dt[1] - self.sx[1][j]
                                dz = dt[2] - self.sx[2][j]
                                hs = hi + self.sh[j]
                                # r floored at 1e-6 h_ij keeps 1/r finite for the self pair (its d = 0 adds nothing)
                                r2 = ti.max(dx * dx + dy * dy + dz * dz, T(2.5e-13) * hs * hs)
                                ir = ti.rsqrt(r2)
                                g, phi = self.softening.pair(r2 * ir, ir, T(2.0) / hs, T)
                                w = self.sm[j] * g
                                bx -= w * dx
                                by -= w * dy
                                bz -= w * dz
                                if ti.static(with_pot):
                                    bp += ti.select(self.order[j] == i, T(0.0), self.sm[j] * phi)  # no self term
                a += ti.Vector([ti.cast(bx, ti.f64), ti.cast(by, ti.f64), ti.cast(bz, ti.f64)])
                p += ti.cast(bp, ti.f64)
            if ti.static(keep):
                self.grav_acc[i] = ti.Vector([self.G * a[0], self.G * a[1], self.G * a[2], ti.cast(m[i], ti.f64)])
            else:
                for c in ti.static(range(self.dim)):
                    acc[i][c] += ti.cast(self.G * a[c], acc.dtype)
            if ti.static(with_pot):
                pot[i] = ti.cast(self.G * p, pot.dtype)

    @ti.func
    def block_sum_term(self, i):
        """(m a, m) of particle i: the terms of the net force that mixed mode removes."""
        g = self.grav_acc[i]
        return ti.Vector([g[3] * g[0], g[3] * g[1], g[3] * g[2], g[3]])

    @ti.kernel
    def _remove_net_force(self, acc: ti.template(), n: ti.i32):
        total = self.net.total[None]  # (sum m a, sum m)
        for i in range(n):
            a = self.grav_acc[i]
            for c in ti.static(range(self.dim)):
                acc[i][c] += ti.cast(a[c] - total[c] / total[3], acc.dtype)


def direct_sum_numpy(x, m, h, G: float, softening: str = "cubic_spline", chunk: int = 256, rows=None):
    """Reference all-pairs sum in numpy float64, vectorised over blocks of ``chunk`` i-particles.

    Same physics as :class:`DirectGravity` (h_ij = (h_i + h_j)/2, j != i, no
    self term). With ``rows=k`` only targets 0..k-1 are computed (every particle
    is still a source). Returns ``(acc, pot)`` as float64 arrays of shapes
    (k, dim) and (k,), k = N by default.
    """
    soft = get_softening(softening)
    x = np.asarray(x, dtype=np.float64)
    m = np.asarray(m, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    k = x.shape[0] if rows is None else int(rows)
    acc = np.zeros((k, x.shape[1]))
    pot = np.zeros(k)
    for s in range(0, k, chunk):
        e = min(k, s + chunk)
        d = x[s:e, None, :] - x[None, :, :]  # (b, N, dim): r_ij_vec = x_i - x_j
        r = np.sqrt(np.einsum("ijk,ijk->ij", d, d))
        hij = 0.5 * (h[s:e, None] + h[None, :])
        g = soft.accel_over_r_np(r, hij)
        phi = soft.potential_np(r, hij)
        idx = np.arange(s, e)
        g[idx - s, idx] = 0.0  # j != i
        phi[idx - s, idx] = 0.0
        acc[s:e] = -G * np.einsum("ij,ijk->ik", m[None, :] * g, d)
        pot[s:e] = G * (phi @ m)
    return acc, pot
