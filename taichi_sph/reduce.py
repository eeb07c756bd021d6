"""Deterministic sums over particles, and prefix sums.

A parallel ``+=`` into one field is an atomic add whose order, and so whose
last bits, change from run to run; a run that must resume bit-identically
cannot use one where a sum steers the run (an error norm, a correction).
:class:`BlockSum` sums fixed blocks of particles in order in parallel, then the
blocks in order: the same bits every run on the same backend.
:func:`prefix_sum` is the running sum of a counting sort (integers, so exact on
any backend), in the blocked form of a parallel scan on a GPU.
"""
import taichi as ti

from . import backend

BLOCK = 1024  # particles per partial sum
SCAN_BLOCK = 1024  # entries per block of prefix_sum's blocked form


def scan_blocks(n: int) -> int:
    """The entries of the ``partial`` field that :func:`prefix_sum` needs for n entries."""
    return max(1, (int(n) + SCAN_BLOCK - 1) // SCAN_BLOCK)


def _blocked(blocked) -> bool:
    """prefix_sum's form: as asked, else blocked off the CPU."""
    return backend.current().arch != "cpu" if blocked is None else bool(blocked)


@ti.func
def prefix_sum(a: ti.template(), n, partial: ti.template(), blocked: ti.template() = None):
    """In place, ``a[k] = a[0] + ... + a[k]`` for k < n (an i32 field). Call it at a kernel's top level:
    its loops are the kernel's own, run one after another.

    ``blocked`` (a compile-time bool; by default, whether the backend is not the CPU): the blocked scan for a GPU (Blelloch 1990's two-level form). Each
    block of ``SCAN_BLOCK`` entries is scanned by one thread. The block totals, in ``partial`` (an i32
    field of at least :func:`scan_blocks` (n) entries), are turned into the blocks' offsets in one serial
    pass, and the offsets are then added in parallel. Without it, one serial pass. That is faster on a
    CPU: 0.39 ms against 0.85 ms for 327,681 entries on 2 EPYC cores. A GPU runs a serial loop on one
    thread, hence the blocked form there."""
    if ti.static(_blocked(blocked)):
        n_blocks = (n + SCAN_BLOCK - 1) // SCAN_BLOCK
        for b in range(n_blocks):
            s = 0
            for k in range(b * SCAN_BLOCK, ti.min(n, (b + 1) * SCAN_BLOCK)):
                s += a[k]
                a[k] = s
            partial[b] = s
        for _ in range(1):  # one thread: each block's offset, the totals of the blocks before it
            t = 0
            for b in range(n_blocks):
                t += partial[b]
                partial[b] = t - partial[b]
        for k in range(n):
            a[k] += partial[k // SCAN_BLOCK]
    else:
        ti.loop_config(serialize=True)
        for k in range(n - 1):
            a[k + 1] += a[k]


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
