"""A neighbour list built once per rate evaluation from a :class:`~.hash_grid.HashGrid` (Verlet 1967's
list with a skin, in the fixed-stride form of GPU SPH codes).

Each particle i keeps, in ``slots`` entries of one flat array (and a spare), the indices j found by
the grid's symmetric gather of reach skin * H_i with r_ij < skin * max(H_i, H_j) (H = scale * h at
the build), in the grid's visiting order. The symmetric gather finds every j with r_ij < H_j within the grid's bound
on H_j (its cell's, :meth:`HashGrid.grow`), so the list holds every pair within max(H_i, H_j) while every h stays
within the skin of its value at the build and inside the grid's bounds. The density iterations and
the force pass read the list instead of scanning cells: the grid's rows hold ~3.5 candidates per
neighbour, and its gather is scalar code with a branch per candidate.

The list holds for particle i while h_i <= skin * h_i(build) (:meth:`holds`) and i's neighbours
fitted its slots (:meth:`build` counts those that did not, for the caller to gather from the grid).
A particle whose h leaves the skin is marked (:meth:`mark`) and listed again (:meth:`relist_marked`).
A pass that needs every pair within max(H_i, H_j), as the forces do, needs every list built at the
current h and within the grid's bounds.
"""
import taichi as ti

from .. import backend


@ti.data_oriented
class NeighbourList:
    """Room for ``slots`` neighbours of each particle of the fields ``x`` (positions) and ``h``
    (smoothing lengths), whose supports are H = ``scale`` * h; ``skin`` >= 1."""

    def __init__(self, x, h, scale: float, slots: int, skin: float = 1.05):
        if not skin >= 1.0:
            raise ValueError(f"skin={skin}: must be >= 1")
        self.x = x
        self.h = h
        self.scale = float(scale)
        capacity = x.shape[0]
        if capacity * (slots + 1) >= 2**31:
            raise ValueError(f"a neighbour list of {slots} slots for {capacity} particles exceeds 2^31 entries")
        self.slots = int(slots)
        self.skin = float(skin)
        self.entries = ti.field(ti.i32, capacity * (self.slots + 1))  # per particle: its slots and a spare
        self.count = ti.field(ti.i32, capacity)  # neighbours of i; slots + 1: they did not fit
        self.h_built = ti.field(backend.current().real, capacity)
        self.stale = ti.field(ti.i32, capacity)  # 1: to be listed again (mark, relist_marked)

    @ti.func
    def begin(self, i):
        """Start particle i's list at its smoothing length now."""
        self.h_built[i] = self.h[i]

    @ti.func
    def offer(self, i, j, dx, count):
        """Append j to i's list if r_ij < skin * max(H_i, H_j) (``dx`` = x_i - x_j); ``count``: the
        neighbours listed so far. Returns the new count (it may exceed the slots: :meth:`finish`)."""
        reach = ti.static(self.skin * self.scale) * ti.max(self.h[i], self.h[j])
        # branch-free: j is always written, to the next slot (the last one, a spare, once they are full),
        # and kept by counting it
        self.entries[i * (self.slots + 1) + ti.min(count, self.slots)] = j
        return count + ti.select(dx.dot(dx) < reach * reach, 1, 0)

    @ti.func
    def finish(self, i, count):
        """End i's list with ``count`` neighbours (more than the slots: not listed)."""
        self.count[i] = ti.min(count, self.slots + 1)

    @ti.func
    def drop(self, i):
        """Particle i has no list (it is gathered from the grid)."""
        self.h_built[i] = self.h[i]
        self.count[i] = self.slots + 1

    @ti.func
    def _add(self, i, j, dx, acc: ti.template()):
        acc[0] = self.offer(i, j, dx, acc[0])

    @ti.kernel
    def _build(self, grid: ti.template(), n: ti.i32, mask: ti.template(), value: ti.i32) -> ti.i32:
        overflow = 0
        for i in range(n):
            if mask[i] == value:
                self.begin(i)
                acc = ti.Vector([0], ti.i32)
                grid.for_each_neighbour(i, self.x[i], ti.static(self.skin * self.scale) * self.h[i], self._add, acc)
                self.finish(i, acc[0])
                if acc[0] > self.slots:
                    overflow += 1
        return overflow

    @ti.kernel
    def clear(self, n: ti.i32):
        """No particle has a list: every gather goes to the grid."""
        for i in range(n):
            self.drop(i)

    def build(self, grid, n: int, skip) -> int:
        """List the neighbours of the first n particles but those with ``skip[i] != 0`` (an i32 field;
        they get no list), from ``grid`` (built from the same x and h). Returns how many particles have
        more neighbours than slots (no list either)."""
        self.clear(n)
        return int(self._build(grid, n, skip, 0))

    @ti.func
    def mark(self, i, pending):
        """Mark particle i to be listed again if it is ``pending`` (its h still changing) and its h left
        the skin; unmark it otherwise. Returns 1 if marked. Call for each of the first n particles
        before :meth:`relist_marked`."""
        self.stale[i] = ti.select(pending and self.h[i] > self.skin * self.h_built[i], 1, 0)
        return self.stale[i]

    def relist_marked(self, grid, n: int) -> int:
        """List again the marked particles (:meth:`mark`) from ``grid`` (covering their h now). Returns how
        many of them have more neighbours than slots. Other particles' lists may then miss a listed-again
        one: list all again before a pass that needs every pair within max(H_i, H_j)."""
        return int(self._build(grid, n, self.stale, 1))

    @ti.func
    def holds(self, i, hi):
        """Whether the list has every j with r_ij < H_i for particle i's smoothing length ``hi``."""
        return self.count[i] <= self.slots and hi <= self.skin * self.h_built[i]

    @ti.func
    def for_each(self, i, grid: ti.template(), work: ti.template(), acc: ti.template()):
        """Call ``work(i, j, dx, acc)`` for every listed j (dx = x_i - x_j, minimum image by ``grid``), in
        the grid's order."""
        xi = self.x[i]
        base = i * (self.slots + 1)
        for s in range(base, base + self.count[i]):
            j = self.entries[s]
            work(i, j, grid.separation(xi, self.x[j]), acc)
