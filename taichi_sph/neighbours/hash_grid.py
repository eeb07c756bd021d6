"""Neighbour search over an unbounded domain: cells in a hash table laid out row by row, multi-level for variable h.

Particles are binned into cubic cells and counting-sorted by bucket (count, prefix
sum, scatter: Hockney & Eastwood 1981's linked cells in sorted form). A cell's bucket
is its linear index in the box of the level's occupied cells, (c - lo + 1) . (1, A, A B)
with A, B the box's padded extents, folded into a table of ~2N buckets (the low bits):
within the box the table is a dense grid, so the cells of a row along x are consecutive
buckets and their particles one contiguous slice; a particle thrown far away folds onto
the table like a hash (Teschner et al. 2003) and only costs a comparison of cell
coordinates. Each bucket's slice is sorted by particle index, so the visiting order, and
so every floating-point sum, is the same run after run.

A gather visits the rows (y, z) of cells within reach and inside the level's occupied box,
and scans each row's slice in one loop; cells farther than the reach, face by face and by
the row's corner distance, are skipped. Where the level's box fits the table, a slice holds
exactly the row's cells; elsewhere each particle's cell is compared with the row's.

Levels: so that a few particles with huge h (a hot blast centre, ejecta in vacuum) do
not make every particle scan huge cells, a grid can hold several levels, each with its
own cell size c_k and the largest support R_k it takes (R_k = c_k, or a multiple of it:
cells smaller than the supports); particle i goes to the first level with R_k >= H_i.
All levels share one table (level k owns buckets [k T, (k+1) T)) and one sort; a build clears and
scans only the buckets of the levels in use (those smaller than the largest, and the first of that
size), so spare levels cost nothing while the supports span less than they cover. A
gather from x_i with reach H_i scans, in every level k, the cells within max(H_i, B_c) (where
the level is dense in the table; elsewhere max(H_i, R_k); or the level's particles directly when
that is fewer), with B_c <= R_k each cell's bound on its
own particles' supports (their largest, with the build's headroom; raised by :meth:`grow` as
an h grows): it finds every j with r_ij < max(H_i, H_j) (as SWIFT's cells keep their particles'
largest h for their pair tests). The rows are cut by R_k, the cells of a row by B_c, and
the row's slice is scanned from its first to its last cell within reach. The level loop runs
at run time: one copy of the pair code.

Two cells may share a bucket: the gather compares true cell coordinates before using
a particle. Axes may be periodic (``box[k] > 0``) with minimum-image separations;
supports must stay below half the periodic length.
"""
import math

import numpy as np
import taichi as ti

from .. import backend
from ..reduce import prefix_sum, scan_blocks

_MAX_CELL = 1 << 28  # cell coordinates are clamped here (far-away particles share edge cells)
_SLACK = 1e-5  # relative: a row this much beyond the reach is still visited (rounding of the cell bounds)


@ti.data_oriented
class HashGrid:
    """Neighbour grid for ``capacity`` particles in ``dim`` dimensions with ``levels`` levels.

    ``box``: per-axis periodic length, 0 for an open axis.
    """

    def __init__(self, capacity: int, dim: int, box=(0.0, 0.0, 0.0), levels: int = 1):
        self.dim = dim
        self.capacity = capacity
        self.levels = levels
        box = tuple(float(b) for b in box)[:dim]
        self.box_lengths = box
        self.periodic = tuple(b > 0 for b in box)
        real = backend.current().real
        self.np_real = backend.current().numpy_real
        self.table_size = 1 << max(10, math.ceil(math.log2(2 * capacity)))
        self.bucket_count = ti.field(ti.i32, levels * self.table_size)
        self.bucket_start = ti.field(ti.i32, levels * self.table_size + 1)
        self._scan_partial = ti.field(ti.i32, scan_blocks(levels * self.table_size + 1))
        self.particle_bucket = ti.field(ti.i32, capacity)  # -1: not binned
        self.particle_level = ti.field(ti.i32, capacity)
        self.particle_cell = ti.Vector.field(dim, ti.i32, capacity)
        self.sorted_index = ti.field(ti.i32, capacity)
        self.sorted_cell = ti.Vector.field(dim, ti.i32, capacity)
        self.sorted_pos = ti.Vector.field(dim, real, capacity)
        self.cell_size = ti.Vector.field(dim, real, levels)
        self.ncell = ti.Vector.field(dim, ti.i32, levels)  # cells per periodic axis
        self.upper = ti.field(real, levels)  # largest smoothing length a level takes
        self.level_reach = ti.field(real, levels)  # largest support of a level's particles (bound)
        self.bucket_reach = ti.field(real, levels * self.table_size)  # the same per bucket (grow)
        self._sizing = ti.field(ti.f64, 2)  # (scale, headroom) of the last sizing: a support is scale * h
        self.count = ti.field(ti.i32, levels)
        self.cell_lo = ti.Vector.field(dim, ti.i32, levels)  # smallest occupied cell per level and axis
        self.cell_hi = ti.Vector.field(dim, ti.i32, levels)
        self.key_lo = ti.Vector.field(dim, ti.i32, levels)  # cell with linear index 0: lo - 1 (open), 0 (periodic)
        self.stride = ti.Vector.field(dim, ti.i64, levels)  # linear cell index = (c - key_lo) . stride
        self.dense = ti.field(ti.i32, levels)  # 1: the level's box fits the table (no two of its cells share a bucket)
        self._cells = ti.field(ti.f64, levels)  # cell size per level, before the periodic axes' rounding
        self._used = ti.field(ti.i32, ())  # the levels the last build binned into (the rest are empty)
        self._error = ti.field(ti.i32, ())  # what the last sizing found wrong (check)
        self._error_value = ti.field(ti.f64, ())
        self._no_h = None  # stands in for h when every particle goes to level 0

    # ------------------------------------------------------------------ build
    def build(self, x, n, cells, h=None, scale=1.0, supports_per_cell=1.0, headroom=1.0):
        """Bin the first ``n`` positions of ``x``.

        ``cells``: the cell size, or one per level (increasing). With ``h``, particle i
        goes to the first level k whose ``supports_per_cell * cells[k]`` is at least
        ``headroom`` times its support ``scale * h_i`` (the last level takes the rest), so
        its h may grow by that factor before the grid stops holding it; without, every
        particle goes to level 0. ``supports_per_cell`` > 1: cells smaller than the supports they hold.
        """
        cells = np.atleast_1d(np.asarray(cells, dtype=np.float64))
        if len(cells) != self.levels:
            raise ValueError(f"{len(cells)} cell sizes given for a grid of {self.levels} levels")
        self._cells.from_numpy(cells)
        self._set_levels(scale, headroom, supports_per_cell)
        self.check()
        if h is None:
            if self._no_h is None:
                self._no_h = ti.field(self.sorted_pos.dtype, self.capacity)
            self._bin(x, n, self._no_h, 0)
        else:
            self._bin(x, n, h, 1)

    @property
    def used_levels(self) -> int:
        """The levels the last build binned into: up to the first as large as the last, which takes
        every larger support (a level the size of an earlier one gets no particle)."""
        return int(self._used[None])

    def check(self) -> None:
        """Raise ValueError for what the last sizing of the levels found wrong (read from the device)."""
        code = int(self._error[None])
        if code == 1:
            raise ValueError(f"neighbour cell size {self._error_value[None]} must be positive and finite")
        if code:
            axis = code - 2
            raise ValueError(
                f"kernel support {self._error_value[None]:.4g} exceeds half the periodic box "
                f"({self.box_lengths[axis]:.4g}) on axis {axis}: lower h_max or use more particles across the box")

    @ti.kernel
    def _set_levels(self, scale: ti.f64, headroom: ti.f64, supports_per_cell: ti.f64):
        """Per level k from its cell size ``_cells[k]``: the cell size per axis (a periodic axis: the
        nearest larger that divides it), the cells per periodic axis, the largest support
        (``supports_per_cell`` cells) and the largest h it takes (that over ``scale * headroom``; the
        last level in use: any); the levels in use; ``_error`` as :meth:`check` reads it."""
        self._error[None] = 0
        self._sizing[0] = scale
        self._sizing[1] = headroom
        last = self._cells[self.levels - 1]
        used = self.levels
        found = 0
        for k in ti.static(range(self.levels)):
            cell = self._cells[k]
            if self._error[None] == 0 and not (cell > 0.0 and cell < 1e300):
                self._error[None] = 1
                self._error_value[None] = cell
            for d in ti.static(range(self.dim)):
                if ti.static(self.periodic[d]):
                    length = ti.static(self.box_lengths[d])
                    if self._error[None] == 0 and cell * supports_per_cell > 0.5 * length * (1 + 1e-12):
                        self._error[None] = 2 + d
                        self._error_value[None] = cell * supports_per_cell
                    nc = ti.max(1, ti.cast(ti.floor(length / cell), ti.i32))
                    self.cell_size[k][d] = length / nc
                    self.ncell[k][d] = nc
                else:
                    self.cell_size[k][d] = cell
                    self.ncell[k][d] = 0
            reach = cell * supports_per_cell  # no support in level k exceeds this
            self.level_reach[k] = reach
            self.upper[k] = reach / (scale * headroom)
            if found == 0 and cell >= last:
                used = k + 1
                found = 1
        for k in ti.static(range(self.levels)):
            if k >= used - 1:
                self.upper[k] = 1e300
        self._used[None] = used

    @ti.func
    def cell_of(self, xi, lev):
        c = ti.Vector.zero(ti.i32, self.dim)
        for k in ti.static(range(self.dim)):
            s = xi[k] / self.cell_size[lev][k]
            s = ti.min(ti.max(s, -_MAX_CELL), _MAX_CELL)
            c[k] = ti.floor(s, ti.i32)
            if ti.static(self.periodic[k]):
                c[k] = c[k] % self.ncell[lev][k]
        return c

    @ti.func
    def wrap(self, c, lev):
        """Cell ``c`` on the periodic axes' cells 0 .. ncell - 1, for a cell less than one period outside
        them (a compare, no integer division)."""
        for k in ti.static(range(self.dim)):
            if ti.static(self.periodic[k]):
                nc = self.ncell[lev][k]
                c[k] += ti.select(c[k] < 0, nc, 0) - ti.select(c[k] >= nc, nc, 0)
        return c

    @ti.func
    def cell_key(self, c, lev):
        """Linear index of cell ``c`` in level ``lev``'s padded box of occupied cells (any integer)."""
        key = ti.cast(0, ti.i64)
        for k in ti.static(range(self.dim)):
            key += ti.cast(c[k] - self.key_lo[lev][k], ti.i64) * self.stride[lev][k]
        return key

    @ti.func
    def bucket_of(self, c, lev):
        return lev * self.table_size + ti.cast(self.cell_key(c, lev) & (self.table_size - 1), ti.i32)

    @ti.func
    def grow(self, i, h):
        """Binned particle i's smoothing length is now ``h`` (changed after the build): raise its bucket's
        bound to cover it, and return whether its level still holds its support: the gathers find every
        pair while each particle's support fits its level."""
        lev = self.particle_level[i]
        self._raise_bound(i, h, lev)
        return self._sizing[0] * ti.cast(h, ti.f64) <= self.level_reach[lev] * (1.0 + 1e-12)

    @ti.func
    def _raise_bound(self, i, h, lev):
        """Raise particle i's bucket's bound to its support for smoothing length ``h``, with the sizing's
        headroom (at most its level's bound)."""
        bound = ti.min(self._sizing[0] * self._sizing[1] * ti.cast(h, ti.f64), ti.cast(self.level_reach[lev], ti.f64))
        ti.atomic_max(self.bucket_reach[self.particle_bucket[i]], ti.cast(bound, self.bucket_reach.dtype))

    @ti.func
    def separation(self, xi, xj):
        """x_i - x_j, by minimum image on periodic axes."""
        d = xi - xj
        for k in ti.static(range(self.dim)):
            if ti.static(self.periodic[k]):  # the nearest image by floor (ti.round is a library call on the
                L = ti.static(self.box_lengths[k])  # CPU), the period a compile-time constant (no division)
                d[k] -= L * ti.floor(d[k] * ti.static(1.0 / L) + 0.5)
        return d

    @ti.kernel
    def _bin(self, x: ti.template(), n: ti.i32, h: ti.template(), by_size: ti.i32):
        """Bin, count, prefix-sum and scatter the first n particles into the levels in use: one
        kernel, its loops run one after another (at small N the launches, not the loops, are the cost)."""
        used = self._used[None]
        n_buckets = used * self.table_size
        for b in range(n_buckets + 1):  # bucket_start[b + 1]: the particles in bucket b, then their running sum
            self.bucket_start[b] = 0
        for k in range(self.levels):
            self.count[k] = 0
            for d in ti.static(range(self.dim)):
                self.cell_lo[k][d] = _MAX_CELL
                self.cell_hi[k][d] = -_MAX_CELL
        for i in range(n):
            lev = 0
            if by_size:
                while lev < used - 1 and h[i] > self.upper[lev]:
                    lev += 1
            c = self.cell_of(x[i], lev)
            self.particle_level[i] = lev
            self.particle_cell[i] = c
            for d in ti.static(range(self.dim)):
                ti.atomic_min(self.cell_lo[lev][d], c[d])
                ti.atomic_max(self.cell_hi[lev][d], c[d])
            ti.atomic_add(self.count[lev], 1)
        for k in range(self.levels):  # the padded box: one empty cell each side, a full period when periodic
            s = ti.cast(1, ti.i64)
            for d in ti.static(range(self.dim)):
                self.stride[k][d] = s
                self.key_lo[k][d] = self.cell_lo[k][d] - 1
                extent = ti.cast(ti.max(self.cell_hi[k][d] - self.cell_lo[k][d], 0), ti.i64) + 3
                if ti.static(self.periodic[d]):  # wrapped cells are 0 .. ncell - 1
                    self.key_lo[k][d] = 0
                    self.cell_lo[k][d] = 0
                    self.cell_hi[k][d] = self.ncell[k][d] - 1
                    extent = ti.cast(self.ncell[k][d], ti.i64)
                s = ti.min(s * extent, ti.i64(1 << 40))  # saturated: far cells only alias, never overflow
            self.dense[k] = ti.select(s <= self.table_size, 1, 0)
        for i in range(n):
            b = self.bucket_of(self.particle_cell[i], self.particle_level[i])
            self.particle_bucket[i] = b
            ti.atomic_add(self.bucket_start[b + 1], 1)
        # exclusive prefix sum: bucket_start[b] = particles in buckets < b
        prefix_sum(self.bucket_start, n_buckets + 1, self._scan_partial)
        # scatter into the buckets' slices
        for b in range(n_buckets):
            self.bucket_count[b] = 0
        for i in range(n):
            b = self.particle_bucket[i]
            slot = self.bucket_start[b] + ti.atomic_add(self.bucket_count[b], 1)
            self.sorted_index[slot] = i
        # insertion sort of each bucket by particle index: a deterministic order
        for b in range(n_buckets):
            s0 = self.bucket_start[b]
            s1 = self.bucket_start[b + 1]
            for s in range(s0 + 1, s1):
                key = self.sorted_index[s]
                t = s - 1
                while t >= s0 and self.sorted_index[t] > key:
                    self.sorted_index[t + 1] = self.sorted_index[t]
                    t -= 1
                self.sorted_index[t + 1] = key
        for s in range(n):
            i = self.sorted_index[s]
            self.sorted_cell[s] = self.particle_cell[i]
            self.sorted_pos[s] = x[i]
        # each bucket's bound on its particles' supports (headroom included), for the symmetric gathers
        for b in range(n_buckets):
            self.bucket_reach[b] = 0.0
            if not by_size:
                self.bucket_reach[b] = self.level_reach[b // self.table_size]
        if by_size:
            for i in range(n):
                self._raise_bound(i, h[i], self.particle_level[i])

    # ----------------------------------------------------------------- gather
    @ti.func
    def for_each_neighbour(self, i, xi, reach, work: ti.template(), acc: ti.template(), symmetric: ti.template() = True):
        """Call ``work(i, j, dx, acc)`` for every binned j with r_ij < reach, and with
        ``symmetric`` also every j with r_ij < H_j (and some beyond).

        ``dx = x_i - x_j`` (minimum image); j == i is included; the caller tests the
        distance against its own support. Cells farther than the reach are skipped.
        Use only after :meth:`build`.
        """
        for lev in range(self.levels):
            if self.count[lev] > 0:
                r = reach
                if ti.static(symmetric):
                    r = ti.max(reach, self.level_reach[lev])
                self._gather_level(i, xi, r, reach, lev, work, acc, symmetric)

    @ti.func
    def _cell_within(self, xi, cx, whole_x, gap2, own, b, lev):
        """Whether cell ``cx`` (unwrapped) of a row at squared distance ``gap2`` from x_i across the other axes,
        bucket ``b``, is within i's reach ``own`` or its bucket's bound on its supports."""
        gx = ti.cast(0.0, self.sorted_pos.dtype)
        if not whole_x and ti.abs(cx) < _MAX_CELL:
            size = self.cell_size[lev][0]
            low = cx * size
            gx = ti.max(0.0, ti.max(low - xi[0], xi[0] - low - size))
        bound = ti.max(own, self.bucket_reach[b]) * (1.0 + _SLACK)
        return gap2 + gx * gx < bound * bound

    @ti.func
    def _gather_level(self, i, xi, reach, own, lev, work: ti.template(), acc: ti.template(), symmetric: ti.template()):
        """The gather in level ``lev`` of the rows within ``reach`` (symmetric: the larger of i's reach ``own``
        and the level's bound); with ``symmetric``, where the level is dense and ``reach`` exceeds ``own``,
        each row trimmed at its ends to the cells within ``own`` or their bucket's bound on its supports."""
        ci = self.cell_of(xi, lev)
        u = ti.Vector.zero(ti.i32, self.dim)  # x_i's cell before periodic wrapping (the rows' gaps are from it)
        lo = ti.Vector.zero(ti.i32, self.dim)  # cell offsets from ci within reach, per axis
        hi = ti.Vector.zero(ti.i32, self.dim)
        whole = ti.Vector.zero(ti.i32, self.dim)  # 1: a periodic axis whose every cell is visited
        n_cells = ti.cast(1, ti.i64)
        for k in ti.static(range(self.dim)):
            size = self.cell_size[lev][k]
            u[k] = ci[k]
            if ti.static(self.periodic[k]):
                u[k] = ti.floor(ti.min(ti.max(xi[k] / size, -_MAX_CELL), _MAX_CELL), ti.i32)
                rings = ti.max(1, ti.ceil(reach / size, ti.i32))
                lo[k] = -rings
                hi[k] = rings
                nc = self.ncell[lev][k]
                if 2 * rings + 1 > nc:  # the rings wrap round: visit each cell of the axis once
                    lo[k] = -ci[k]
                    hi[k] = nc - 1 - ci[k]
                    whole[k] = 1
            else:  # the cells whose slab along k is within reach (the clamp edge keeps one ring), inside
                lo[k] = -1  # the level's occupied box (the cells beyond are empty)
                hi[k] = 1
                if ti.abs(ci[k]) < _MAX_CELL - 1:
                    s_lo = ti.min(ti.max((xi[k] - reach) / size, -_MAX_CELL), _MAX_CELL)
                    s_hi = ti.min(ti.max((xi[k] + reach) / size, -_MAX_CELL), _MAX_CELL)
                    lo[k] = ti.floor(s_lo, ti.i32) - ci[k]
                    hi[k] = ti.floor(s_hi, ti.i32) - ci[k]
                lo[k] = ti.max(lo[k], self.cell_lo[lev][k] - ci[k])
                hi[k] = ti.min(hi[k], self.cell_hi[lev][k] - ci[k])
            n_cells *= ti.cast(ti.max(hi[k] - lo[k] + 1, 0), ti.i64)
        if n_cells > self.count[lev]:  # fewer particles than cells: take them all
            for s in range(self.bucket_start[lev * self.table_size], self.bucket_start[(lev + 1) * self.table_size]):
                work(i, self.sorted_index[s], self.separation(xi, self.sorted_pos[s]), acc)
        elif n_cells > 0:  # 0 cells: x_i's reach misses the level's occupied box
            base = lev * self.table_size
            row_len = hi[0] - lo[0] + 1
            reach2 = (reach * (1.0 + _SLACK)) ** 2  # rows are cut by the reach, with a rounding slack
            for off in ti.grouped(ti.ndrange(*[(lo[k], hi[k] + 1) if k else (0, 1) for k in range(self.dim)])):
                # distance from x_i to the row (y, z) of cells across the axes other than x, but those whose
                # every cell is visited and the cells at the clamp edge (never skipped)
                gap2 = ti.cast(0.0, self.sorted_pos.dtype)
                for k in ti.static(range(1, self.dim)):
                    if not whole[k] and ti.abs(u[k] + off[k]) < _MAX_CELL:
                        low = (u[k] + off[k]) * self.cell_size[lev][k]
                        gap = ti.max(0.0, ti.max(low - xi[k], xi[k] - low - self.cell_size[lev][k]))
                        gap2 += gap * gap
                if gap2 < reach2:
                    c = ci + off
                    c[0] = ci[0] + lo[0]  # the row's first cell
                    c = self.wrap(c, lev)
                    first = ti.cast(self.cell_key(c, lev) & (self.table_size - 1), ti.i32)
                    contiguous = first + row_len <= self.table_size
                    if ti.static(self.periodic[0]):  # a row that wraps round the period is not one slice
                        contiguous = contiguous and ci[0] + lo[0] >= 0 and ci[0] + hi[0] < self.ncell[lev][0]
                    if contiguous and self.dense[lev]:  # the slice holds exactly the row's cells
                        c_lo = 0
                        c_hi = row_len
                        if ti.static(symmetric):
                            if reach > own:  # the row's ends trimmed to the cells within i's reach or their own bound
                                while c_lo < row_len and not self._cell_within(xi, u[0] + lo[0] + c_lo, whole[0], gap2,
                                                                               own, base + first + c_lo, lev):
                                    c_lo += 1
                                while c_hi > c_lo and not self._cell_within(xi, u[0] + lo[0] + c_hi - 1, whole[0], gap2,
                                                                            own, base + first + c_hi - 1, lev):
                                    c_hi -= 1
                        for s in range(self.bucket_start[base + first + c_lo], self.bucket_start[base + first + c_hi]):
                            work(i, self.sorted_index[s], self.separation(xi, self.sorted_pos[s]), acc)
                    elif contiguous:
                        for s in range(self.bucket_start[base + first], self.bucket_start[base + first + row_len]):
                            cs = self.sorted_cell[s]
                            same = cs[0] - c[0] >= 0 and cs[0] - c[0] < row_len
                            for k in ti.static(range(1, self.dim)):
                                same = same and cs[k] == c[k]
                            if same:
                                work(i, self.sorted_index[s], self.separation(xi, self.sorted_pos[s]), acc)
                    else:
                        for dx in range(row_len):
                            cc = c
                            cc[0] += dx
                            cc = self.wrap(cc, lev)
                            b = self.bucket_of(cc, lev)
                            for s in range(self.bucket_start[b], self.bucket_start[b + 1]):
                                if all(self.sorted_cell[s] == cc):
                                    work(i, self.sorted_index[s], self.separation(xi, self.sorted_pos[s]), acc)


@ti.data_oriented
class NeighbourSearch(HashGrid):
    """A multi-level :class:`HashGrid` sized from the particles' support radii H = scale * h.

    Cells are half the supports they hold (``SUPPORTS_PER_CELL``): level k's cell is
    2^k c_0 / 2 with c_0 the median support (times a margin); the last level's is half the
    largest support (times the margin, within half a periodic box). A gather of reach H
    then scans rows of 5 cells, (2.5 H)^3 around x_i instead of (3 H)^3: measured on the
    31,740-particle impact, the density pass 1.5x faster than with support-sized cells.

    The levels are sized on the device, so a rebuild reads nothing back: the median of h as the
    upper edge of its bin in a histogram of h's float32 bit patterns (their top 16 bits: bins
    2^-7 wide in relative terms, counted with integer atomics, so the same bits every run), the
    largest by an atomic max, and the cells from those two.
    """

    SUPPORTS_PER_CELL = 2.0
    _KEY_SHIFT = 16  # a histogram bin: the float32 bit patterns with the same top 16 bits
    _KEYS = 1 << (31 - _KEY_SHIFT)  # non-negative float32 patterns (sign bit 0)

    def __init__(self, capacity, dim, box=(0.0, 0.0, 0.0), levels=5):
        super().__init__(capacity, dim, box, levels=levels)
        self._hist = ti.field(ti.i32, self._KEYS + 1)  # hist[k + 1]: particles in bin k, then the running sum
        self._hist_partial = ti.field(ti.i32, scan_blocks(self._KEYS + 1))
        self._h_stats = ti.field(self.sorted_pos.dtype, 2)  # (median bin's upper edge, largest h)
        self._median_key = ti.field(ti.i32, ())
        periodic = [b for b in self.box_lengths if b > 0]
        self._half_box = 0.5 * min(periodic) if periodic else math.inf

    @ti.kernel
    def _median_and_max(self, h: ti.template(), n: ti.i32):
        """``_h_stats`` = (the upper edge of the bin holding the lower median of h[0..n-1], max h)."""
        for k in self._hist:
            self._hist[k] = 0
        self._h_stats[1] = 0.0
        self._median_key[None] = 0
        for i in range(n):
            bits = ti.bit_cast(ti.cast(ti.abs(h[i]), ti.f32), ti.i32)
            ti.atomic_add(self._hist[(bits >> self._KEY_SHIFT) + 1], 1)
            ti.atomic_max(self._h_stats[1], h[i])
        prefix_sum(self._hist, self._KEYS + 1, self._hist_partial)
        rank = (n + 1) // 2  # the lower median's rank (1-based)
        for k in range(self._KEYS):
            if self._hist[k] < rank and self._hist[k + 1] >= rank:
                self._median_key[None] = k
        self._h_stats[0] = ti.cast(ti.bit_cast((self._median_key[None] + 1) << self._KEY_SHIFT, ti.f32),
                                   self._h_stats.dtype)

    def rebuild(self, x, n, h, scale, margin=1.05):
        """Bin by support radius H = scale * h (``h`` a field); ``margin`` leaves room for every h to grow
        (each particle's level holds supports ``margin`` times its own). Sized on the device, so nothing
        comes back: :meth:`check` raises what the sizing found wrong (a support over half a periodic
        box, a non-finite h); call it after the next read from the device."""
        self._median_and_max(h, n)
        self._size_from_h(scale, margin)
        self._set_levels(scale, margin, self.SUPPORTS_PER_CELL)
        self._bin(x, n, h, 1)

    @ti.kernel
    def _size_from_h(self, scale: ti.f64, margin: ti.f64):
        """``_cells`` from ``_h_stats``: level k holds supports up to min(2^k c_0, top), the last
        max(top, c_0), with c_0 = scale * median * margin and top = scale * max h * margin (at most
        half a periodic box, unless the largest support is already over it: :meth:`check` says so)."""
        c0 = scale * ti.cast(self._h_stats[0], ti.f64) * margin
        largest = scale * ti.cast(self._h_stats[1], ti.f64)
        top = largest * margin
        if ti.static(math.isfinite(self._half_box)):
            if largest <= self._half_box:
                top = ti.min(top, self._half_box)
        for k in ti.static(range(self.levels - 1)):
            self._cells[k] = ti.min(c0 * 2.0**k, top) / self.SUPPORTS_PER_CELL
        self._cells[self.levels - 1] = ti.max(top, c0) / self.SUPPORTS_PER_CELL
