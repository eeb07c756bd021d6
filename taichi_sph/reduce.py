"""Deterministic sums over particles.

A parallel ``+=`` into one field is an atomic add whose order, and so whose
last bits, change from run to run; a run that must resume bit-identically
cannot use one where a sum steers the run (an error norm, a correction).
:class:`BlockSum` sums fixed blocks of particles in order in parallel, then the
blocks in order: the same bits every run on the same backend.
"""
import taichi as ti

BLOCK = 1024  # particles per partial sum


@ti.data_oriented
class BlockSum:
    """Sum over particles 0..n-1 of ``owner.block_sum_term(i)``, a ``@ti.func`` method giving a
    ``width``-vector, in float64.

    ``run(n)`` leaves the sum in ``total[None]`` (for kernels); ``__call__(n)`` also returns it.
    """

    def __init__(self, owner, width: int, capacity: int):
        self.owner = owner
        self.width = int(width)
        self.partial = ti.Vector.field(self.width, ti.f64, max(1, (capacity + BLOCK - 1) // BLOCK))
        self.total = ti.Vector.field(self.width, ti.f64, ())

    def __call__(self, n: int):
        self._sum(int(n))
        return self.total.to_numpy()

    def run(self, n: int) -> None:
        self._sum(int(n))

    @ti.kernel
    def _sum(self, n: ti.i32):
        for b in range((n + BLOCK - 1) // BLOCK):
            s = ti.Vector.zero(ti.f64, self.width)
            for i in range(b * BLOCK, ti.min(n, (b + 1) * BLOCK)):
                s += self.owner.block_sum_term(i)
            self.partial[b] = s
        for _ in range(1):  # one serial pass over the blocks
            t = ti.Vector.zero(ti.f64, self.width)
            for b in range((n + BLOCK - 1) // BLOCK):
                t += self.partial[b]
            self.total[None] = t
