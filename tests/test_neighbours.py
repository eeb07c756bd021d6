"""Neighbour search (taichi_sph.neighbours: NeighbourSearch and HashGrid) against brute force.

For each particle i the gather must visit every j with |x_i - x_j| < max(H_i, H_j)
(H the kernel support radius), minimum image on periodic axes, and the
callback's distance test must leave exactly the brute-force O(N^2) set (as
SWIFT's test27cells does for its cell search). Point sets: uniform random,
clustered (tight Gaussian clumps on a thin background), multi-scale (H over a
factor 100), in 1D, 2D and 3D, open, fully and partly periodic, plus particles
flung 1e6 (and 1e9, past the cell clamp) away. The multi-level NeighbourSearch
(what the hydro uses) is checked on the two 3D layouts of the scenes (each
instance compiles five grids); one HashGrid on every layout, including cells
smaller than the supports (multi-ring reach). Also: bit-identical sums in gather
order across builds, and ValueError for bad cell sizes. In float32 runs
(``TAICHI_SPH_PRECISION=f32``) the brute force takes the inputs as float32 holds them,
and a pair within 2e-6 of its radius may fall either side.
"""
import numpy as np
import pytest
import taichi as ti

from taichi_sph import backend
from taichi_sph.neighbours import HashGrid, NeighbourSearch


@ti.data_oriented
class Gather:
    """Run ``search.for_each_neighbour(i, x_i, R_i, work, acc)`` for every particle; record the visits.

    ``search`` is a :class:`HashGrid` (R = the reach to scan) or a :class:`NeighbourSearch`
    (R = H_i). The callback keeps j when |dx| < max(H_i, H_j) (``symmetric[None] == 1``) or
    |dx| < H_i. Per particle: the kept j in gather order (up to ``kmax``), their count,
    sum |dx| and an order-dependent float hash of the sequence.
    """

    def __init__(self, search, x, H, R, kmax):
        n = x.shape[0]
        self.search, self.x, self.H, self.R, self.kmax = search, x, H, R, kmax
        real = backend.current().real
        self.symmetric = ti.field(ti.i32, ())
        self.nbr = ti.field(ti.i32, (n, kmax))
        self.count = ti.field(ti.i32, n)
        self.visited = ti.field(ti.i32, n)  # candidates offered, before the distance test
        self.rsum = ti.field(real, n)
        self.chain = ti.field(real, n)

    @ti.func
    def work(self, i, j, dx, acc: ti.template()):
        acc[3] += 1.0
        r = dx.norm()
        radius = self.H[i]
        if self.symmetric[None] == 1:
            radius = ti.max(self.H[i], self.H[j])
        if r < radius:
            k = ti.cast(acc[0], ti.i32)
            if k < self.kmax:
                self.nbr[i, k] = j
            acc[0] += 1.0
            acc[1] += r
            acc[2] = 0.75 * acc[2] + ti.sin(0.37 * j + 13.0 * r)  # depends on the visiting order

    @ti.kernel
    def run(self, n: ti.i32):
        for i in range(n):
            acc = ti.Vector([0.0, 0.0, 0.0, 0.0])
            self.search.for_each_neighbour(i, self.x[i], self.R[i], self.work, acc)
            self.count[i] = ti.cast(acc[0], ti.i32)
            self.rsum[i] = acc[1]
            self.chain[i] = acc[2]
            self.visited[i] = ti.cast(acc[3], ti.i32)


CAP = 512  # capacity of the shared searchers; each (kind, dim, box) compiles its kernels once
SCALE = 2.0  # H = SCALE * h for NeighbourSearch (the kernels' support of 2h)


def _pad(a, cap):
    out = np.zeros((cap,) + a.shape[1:], dtype=backend.current().numpy_real)
    out[: len(a)] = a
    return out


class Tools:
    """Fields, searcher and gather for one (kind, dim, box): built once, reloaded per test.

    ``kind``: "search" (:class:`NeighbourSearch`, what the hydro uses) or "grid" (one :class:`HashGrid`).
    """

    def __init__(self, kind, dim, box, cap=CAP):
        real = backend.current().real
        self.kind, self.dim, self.cap = kind, dim, cap
        self.box = tuple(box) + (0.0,) * (3 - len(box))
        self.x = ti.Vector.field(dim, real, cap)
        self.H = ti.field(real, cap)
        self.h = ti.field(real, cap)
        self.R = ti.field(real, cap)
        self.search = NeighbourSearch(cap, dim, self.box) if kind == "search" else HashGrid(cap, dim, self.box)
        self.gather = Gather(self.search, self.x, self.H, self.R, cap)

    @property
    def grid(self):
        assert self.kind == "grid"
        return self.search

    def load(self, x, H, R=None):
        assert x.shape[1] == self.dim and len(x) <= self.cap
        self.x.from_numpy(_pad(x, self.cap))
        self.H.from_numpy(_pad(H, self.cap))
        self.h.from_numpy(_pad(H / SCALE, self.cap))
        self.R.from_numpy(_pad(np.broadcast_to(H if R is None else R, H.shape).astype(np.float64), self.cap))

    def run(self, x, H, cell=None, reach=None, symmetric=True):
        """Load, build, gather: (neighbour index arrays in gather order, counts, sum |dx|, chain).

        grid: cells of side ``cell`` (default max H), each particle scans ``reach`` (default H_i).
        search: binned by H = SCALE h, each particle gathers with its own H_i.
        """
        n = len(x)
        self.load(x, H, reach)
        if self.kind == "search":
            self.search.rebuild(self.x, n, self.h, SCALE)
            self.search.check()
        else:
            self.search.build(self.x, n, float(H.max()) * 1.0001 if cell is None else cell)
        self.gather.symmetric[None] = int(symmetric)
        self.gather.run(n)
        counts = self.gather.count.to_numpy()[:n]
        nbr = self.gather.nbr.to_numpy()[:n]
        sets = [nbr[i, : counts[i]] for i in range(n)]
        return sets, counts, self.gather.rsum.to_numpy()[:n], self.gather.chain.to_numpy()[:n]


_TOOLS = {}


def tools(dim, box=(), kind="search"):
    box = tuple(float(b) for b in box) + (0.0,) * (3 - len(box))
    if (kind, dim, box) not in _TOOLS:
        _TOOLS[kind, dim, box] = Tools(kind, dim, box)
    return _TOOLS[kind, dim, box]


def _precision():
    """(band, rtol, atol) of the run's reals: a pair within ``band`` (relative) of its support radius
    may fall either side of it (float32: the kernel's rounding of r_ij, not numpy's; float64: no
    band, the sets exactly); a particle's sum |dx| is good to rtol, plus atol max(1, |x_i|) per pair."""
    return (0.0, 1e-10, 1e-12) if backend.current().real == ti.f64 else (2e-6, 1e-5, 1e-6)


def brute_force(x, H, box=(0.0, 0.0, 0.0), symmetric=True, band=0.0):
    """Neighbour sets, sum |dx| and the pairs within ``band`` (relative) of their radius, by O(N^2)
    numpy, minimum image on periodic axes."""
    n, dim = x.shape
    d = x[:, None, :] - x[None, :, :]
    for k in range(dim):
        if box[k] > 0:
            d[..., k] -= box[k] * np.round(d[..., k] / box[k])
    r = np.sqrt(np.sum(d * d, axis=-1))
    radius = np.maximum(H[:, None], H[None, :]) if symmetric else H[:, None]
    mask = r < radius
    sets = [np.flatnonzero(mask[i]) for i in range(n)]
    rsum = np.where(mask, r, 0.0).sum(axis=1)
    edge = np.abs(r - radius) <= band * radius if band > 0 else np.zeros_like(mask)
    return sets, rsum, [np.flatnonzero(edge[i]) for i in range(n)]


def check_against_brute_force(x, H, box=(), kind="search", symmetric=True, **run):
    """The gather's sets against brute force on the inputs as the run's reals hold them (in float32,
    a pair within the precision's band of its radius may be either way)."""
    real = backend.current().numpy_real
    x, H = x.astype(real).astype(np.float64), H.astype(real).astype(np.float64)
    band, rtol, atol = _precision()
    t = tools(x.shape[1], box, kind)
    sets, counts, rsum, _ = t.run(x, H, symmetric=symmetric, **run)
    ref, rsum_ref, edge = brute_force(x, H, t.box, symmetric, band)
    n = len(x)
    for i in range(n):
        got = np.sort(sets[i])
        assert len(np.unique(got)) == len(got), f"particle {i} visited a neighbour twice"
        sure = np.setdiff1d(ref[i], edge[i])
        missing, extra = np.setdiff1d(sure, got), np.setdiff1d(got, np.union1d(ref[i], edge[i]))
        assert missing.size == 0 and extra.size == 0, (
            f"particle {i} (x={x[i]}, H={H[i]}): missed {missing.tolist()}, found beyond its support {extra.tolist()}")
        if not band:
            np.testing.assert_array_equal(got, ref[i], err_msg=f"neighbour set of particle {i}")
    # every particle is its own neighbour, and the separations handed to the callback are right
    assert all(i in s for i, s in enumerate(sets))
    assert np.all(t.gather.visited.to_numpy()[:n] >= counts)
    changed = np.array([np.setxor1d(sets[i], ref[i]).size > 0 for i in range(n)])  # an edge pair either way
    tol = rtol * np.abs(rsum_ref) + atol * np.maximum(1.0, np.abs(x).max(axis=1)) * counts
    err = np.abs(rsum - rsum_ref)
    bad = np.flatnonzero((err > tol) & ~changed)
    assert bad.size == 0, f"sum |dx| of particle {bad[0]}: {rsum[bad[0]]}, expected {rsum_ref[bad[0]]}"
    return sets, t


# ------------------------------------------------------------------ point sets
def uniform(rng, n, dim, L=1.0):
    x = rng.uniform(0.0, L, (n, dim))
    H = np.full(n, 2.4 * L * (1.0 / n) ** (1.0 / dim) * rng.uniform(0.8, 1.2, n))
    return x, H


def clustered(rng, n, dim, L=1.0):
    """A few tight Gaussian clumps (sigma ~ 0.005-0.02 L) on a uniform background; H from the
    distance to the 8th nearest neighbour (adaptive, as SPH would set it)."""
    n_bg = n // 4
    centres = rng.uniform(0.2 * L, 0.8 * L, (4, dim))
    sig = np.array([0.005, 0.01, 0.02, 0.008]) * L
    which = rng.integers(0, 4, n - n_bg)
    clumps = centres[which] + rng.normal(size=(n - n_bg, dim)) * sig[which, None]
    x = np.concatenate([rng.uniform(0, L, (n_bg, dim)), clumps])
    d = np.sqrt(((x[:, None, :] - x[None, :, :]) ** 2).sum(-1))
    H = np.sort(d, axis=1)[:, min(8, n - 1)] * 1.3
    return x, H


def multiscale(rng, n, dim, L=1.0):
    """H log-uniform over a factor 100 between particles."""
    x = rng.uniform(0.0, L, (n, dim))
    H = 0.25 * L * 10.0 ** rng.uniform(-2.0, 0.0, n)
    H[0], H[1] = 0.25 * L, 0.0025 * L  # the full factor 100
    return x, H


SETS = {"uniform": uniform, "clustered": clustered, "multiscale": multiscale}
SIZES = {1: 300, 2: 400, 3: CAP}


# ------------------------------------------- NeighbourSearch (what the hydro uses)
# (each NeighbourSearch compiles five grids: kept to the two 3D layouts the scenes use)
@pytest.mark.parametrize("box", [(), (0.0, 0.6, 0.6)], ids=["open", "periodic-yz"])
@pytest.mark.parametrize("kind", list(SETS))
def test_search_matches_brute_force(kind, box):
    rng = np.random.default_rng(31 + len(kind) + len(box))
    x, H = SETS[kind](rng, CAP, 3)
    if box:
        x[:, 1:] *= 0.6
        H = np.minimum(H, 0.3 / 1.06)
        x[:, 1:] += 0.6 * rng.integers(-2, 3, (len(x), 2))  # unwrapped positions
    else:
        x -= 0.5
    _, t = check_against_brute_force(x, H, box)
    # the multi-scale set really spreads over several levels
    if kind == "multiscale":
        levels = np.bincount(t.search.particle_level.to_numpy()[: len(x)], minlength=t.search.levels)
        assert levels.sum() == len(x) and np.array_equal(levels, t.search.count.to_numpy()), levels
        assert sum(1 for c in levels if c) >= 3, levels


def test_search_particle_flung_far_away():
    rng = np.random.default_rng(12)
    x, H = uniform(rng, 300, 3)
    x[0] = 1e6
    x[1] = -1e6
    x[2] = x[1] + 0.3 * H[2]
    x[3] = (1e6, 0.0, 0.0)
    H[4] = 30 * H.max()  # one huge support: its own level, it sees (nearly) everyone
    sets, _ = check_against_brute_force(x, H)
    assert list(sets[0]) == [0] and list(sets[3]) == [3]
    assert sorted(sets[1]) == [1, 2]
    assert len(sets[4]) >= len(x) - 4


def test_search_is_deterministic():
    """Two builds and gathers give bit-identical order-dependent float sums and the same order."""
    rng = np.random.default_rng(99)
    x, H = clustered(rng, CAP, 3)
    t = tools(3)
    sets1, _, rsum1, chain1 = t.run(x, H)
    assert max(len(s) for s in sets1) > 100  # crowded cells: slot order would matter
    sets2, _, rsum2, chain2 = t.run(x.copy(), H.copy())
    assert chain1.tobytes() == chain2.tobytes()
    assert rsum1.tobytes() == rsum2.tobytes()
    assert all(np.array_equal(a, b) for a, b in zip(sets1, sets2))  # same visiting order


def test_search_rebuild_after_moving_particles():
    """Rebuilt on moved particles and changed supports: the new exact sets (no stale bins)."""
    rng = np.random.default_rng(8)
    x, H = multiscale(rng, 300, 3)
    check_against_brute_force(x, H)
    x2 = x + rng.normal(scale=0.2, size=x.shape)
    x2[:10] *= 50.0
    check_against_brute_force(x2, H[::-1].copy())
    check_against_brute_force(x2[:150], H[:150])  # fewer particles than last time


@ti.kernel
def _grow(search: ti.template(), h: ti.template(), n: ti.i32) -> ti.i32:
    fits = 0
    for i in range(n):
        fits += ti.select(search.grow(i, h[i]), 1, 0)
    return fits


def test_search_supports_grown_after_the_build():
    """Supports grown after the build (up to their level's bound, as the h solve grows them) and recorded
    with ``grow``: the symmetric gathers still find every j with r_ij < H_j, and visit few candidates
    beyond the own-reach gather (each bucket's bound on its supports, not its level's, cuts the cells)."""
    rng = np.random.default_rng(17)
    n = 3000
    x = rng.random((n, 3))
    H = np.where(rng.random(n) < 0.8, 0.1, 0.17) * rng.uniform(0.9, 1.0, n)  # two levels, each many cells
    t = Tools("search", 3, (), cap=n)
    _, counts, _, _ = t.run(x, H)
    # candidates per neighbour: 3.1 (4.3 with each level's bound for every bucket)
    assert t.gather.visited.to_numpy()[:n].sum() < 3.5 * counts.sum()
    level = t.search.particle_level.to_numpy()[:n]
    reach = t.search.level_reach.to_numpy()[level]
    H2 = H.copy()
    grown = rng.random(n) < 0.3
    H2[grown] = np.minimum(H[grown] * rng.uniform(1.0, 1.8, grown.sum()), reach[grown] * (1 - 1e-6))
    t.H.from_numpy(_pad(H2, t.cap))
    t.R.from_numpy(_pad(H2, t.cap))
    t.h.from_numpy(_pad(H2 / SCALE, t.cap))
    assert _grow(t.search, t.h, n) == n
    t.gather.run(n)
    counts = t.gather.count.to_numpy()[:n]
    nbr = t.gather.nbr.to_numpy()[:n]
    ref, _, edge = brute_force(x, H2, t.box, True, _precision()[0])
    for i in range(n):
        assert set(nbr[i, : counts[i]]) ^ set(ref[i]) <= set(edge[i]), i


def test_search_levels_by_need():
    """Supports spanning less than the spare levels cover: only the levels in use are binned and scanned,
    and a narrow build after a wide one (stale buckets above) and a wide one after it find the exact sets."""
    rng = np.random.default_rng(5)
    x, H_wide = multiscale(rng, 300, 3)
    _, t = check_against_brute_force(x, H_wide)
    assert t.search.used_levels == t.search.levels
    H_narrow = H_wide[0] * rng.uniform(0.7, 1.3, len(x))  # a factor 1.9: two levels
    check_against_brute_force(x, H_narrow)
    assert t.search.used_levels == 2, t.search.level_reach.to_numpy()
    assert np.array_equal(np.flatnonzero(t.search.count.to_numpy()), [0, 1])
    check_against_brute_force(x, H_wide)


@pytest.mark.parametrize("kind", ["multiscale", "equal", "two", "odd"])
def test_search_median_and_largest_h_on_the_device(kind):
    """The grid's sizes come from the device: the median's bin edge within 2^-7 above numpy's lower
    median, the largest h exact."""
    rng = np.random.default_rng(17)
    n = {"two": 2, "odd": 301}.get(kind, CAP)
    _, H = multiscale(rng, n, 3)
    if kind == "equal":
        H[: n // 2 + 3] = 0.0123  # the median sits on a run of equal values
    t = tools(3)
    t.h.from_numpy(_pad(H, CAP))
    H = t.h.to_numpy()[:n]  # in the field's precision
    t.search._median_and_max(t.h, n)
    edge, top = t.search._h_stats.to_numpy()
    lower_median = np.sort(H)[(n + 1) // 2 - 1]
    assert lower_median <= edge <= lower_median * (1 + 2.0**-7), (edge, lower_median)
    assert top == H.max()


# ----------------------------------------------------------- one HashGrid
@pytest.mark.parametrize("kind", list(SETS))
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_grid_open_domain_matches_brute_force(kind, dim):
    rng = np.random.default_rng(1000 * dim + len(kind))
    x, H = SETS[kind](rng, SIZES[dim], dim)
    x -= 0.5  # straddle the origin: cells -1 and 0 must stay distinct
    check_against_brute_force(x, H, kind="grid")


PERIODIC = [
    (1, (1.0,)),
    (2, (0.0, 0.7)),  # periodic in y only
    (3, (1.0, 1.0, 1.0)),
    (3, (1.0, 0.0, 0.8)),  # periodic in x and z (open y); the y-z case is tested with NeighbourSearch
]


@pytest.mark.parametrize("dim,box", PERIODIC, ids=lambda v: str(v).replace(" ", ""))
@pytest.mark.parametrize("kind", list(SETS))
def test_grid_periodic_matches_brute_force(kind, dim, box):
    rng = np.random.default_rng(7 + dim + 10 * len(kind) + int(100 * sum(box)))
    x, H = SETS[kind](rng, SIZES[dim], dim)
    L = np.array([b if b > 0 else 1.0 for b in box])
    x *= L  # fill the periodic lengths (open axes keep [0, 1))
    # the cap: support at most half the smallest periodic length
    half = 0.5 * min(b for b in box if b > 0)
    H = np.minimum(H, 0.999 * half)
    # positions outside the primary box (the integrator does not wrap them)
    for k, b in enumerate(box):
        if b > 0:
            x[:, k] += b * rng.integers(-2, 3, len(x))
    check_against_brute_force(x, H, box, kind="grid")


@pytest.mark.parametrize("support_fraction", [0.49, 0.34, 0.26])
def test_grid_periodic_few_cells(support_fraction):
    """Support close to half the box: 2 or 3 cells per periodic axis (offset range edge cases)."""
    rng = np.random.default_rng(5)
    box = (1.0, 1.0, 1.0)
    x = rng.uniform(0.0, 1.0, (300, 3))
    H = np.full(len(x), support_fraction) * rng.uniform(0.3, 1.0, len(x))
    H[0] = support_fraction
    _, t = check_against_brute_force(x, H, box, kind="grid")
    assert t.grid.ncell.to_numpy()[0][0] == int(1.0 // (support_fraction * 1.0001))


@pytest.mark.parametrize(
    "dim,box", [(3, ()), (3, (1.0, 1.0, 1.0)), (2, (0.0, 0.7)), (1, (1.0,))], ids=["open3", "periodic3", "y2", "x1"]
)
@pytest.mark.parametrize("cell_fraction", [0.5, 0.23, 0.07])
def test_grid_multi_ring_reach(dim, box, cell_fraction):
    """Cells smaller than the supports: scanning ceil(reach/cell) rings (and wrapping round a
    periodic axis, or visiting every particle) finds each j with |dx| < H_i."""
    rng = np.random.default_rng(17 + dim + int(100 * cell_fraction))
    x, H = multiscale(rng, SIZES[dim], dim)
    for k, b in enumerate(box):
        if b > 0:
            x[:, k] *= b
            H = np.minimum(H, 0.45 * b)
    cell = cell_fraction * H.max()
    # own-support criterion, each particle reaching its own H
    check_against_brute_force(x, H, box, kind="grid", cell=cell, symmetric=False)
    # symmetric criterion: reach the largest support
    check_against_brute_force(x, H, box, kind="grid", cell=cell, reach=np.full(len(x), H.max()))


def test_grid_every_pair_when_support_covers_everything():
    """Open box, H larger than the whole cloud: everyone is everyone's neighbour."""
    rng = np.random.default_rng(3)
    x = rng.uniform(0.0, 1.0, (60, 3))
    H = np.full(60, 2.0)
    sets, _ = check_against_brute_force(x, H, kind="grid")
    assert all(len(s) == 60 for s in sets)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_grid_particle_flung_far_away(dim):
    rng = np.random.default_rng(11 + dim)
    x, H = uniform(rng, 200, dim)
    x[0] = 1e6  # alone, far away on every axis
    x[1] = -1e6
    x[2] = x[1] + 0.3 * H[2]  # a far-away pair that must still find each other
    x[3, 0] = 1e6 if dim > 1 else 5e5  # far along x only
    sets, _ = check_against_brute_force(x, H, kind="grid")
    assert list(sets[0]) == [0] and list(sets[3]) == [3]
    assert sorted(sets[1]) == [1, 2] and sorted(sets[2]) == [1, 2]


def test_search_particle_flung_far_away_partly_periodic():
    rng = np.random.default_rng(21)
    box = (0.0, 0.6, 0.6)
    x, H = uniform(rng, 300, 3)
    x[:, 1:] *= 0.6
    H = np.minimum(H, 0.28)
    x[0, 0] = 1e6
    x[1, 0] = -1e6
    x[2] = x[1] + np.array([0.0, 0.5, 0.5])  # neighbour of 1 through the periodic y, z faces
    sets, _ = check_against_brute_force(x, H, box)
    assert list(sets[0]) == [0]
    assert sorted(sets[1]) == [1, 2]


def test_grid_cells_at_the_clamp():
    """Positions beyond the clamp of the cell coordinates (2^28 cells) still give exact sets."""
    rng = np.random.default_rng(4)
    x, H = uniform(rng, 100, 2)
    H[:] = 0.05
    x[0] = (1e9, 1e9)
    x[1] = (1e9 + 0.01, 1e9)
    x[2] = (3e9, 1e9)  # clamped into the same edge cell as 0 and 1, but far from them
    sets, _ = check_against_brute_force(x, H, kind="grid")
    assert sorted(sets[0]) == [0, 1] and list(sets[2]) == [2]


def test_grid_cell_larger_than_support():
    rng = np.random.default_rng(9)
    x, H = multiscale(rng, 300, 3)
    check_against_brute_force(x, H, kind="grid", cell=1.7 * H.max())


@pytest.mark.parametrize("box", [(), (1.0, 1.0, 1.0)], ids=["open", "periodic"])
def test_grid_is_deterministic(box):
    rng = np.random.default_rng(97)
    x, H = clustered(rng, CAP, 3)
    H = np.minimum(H, 0.3)
    t = tools(3, box, "grid")
    sets1, _, rsum1, chain1 = t.run(x, H)
    sets2, _, rsum2, chain2 = t.run(x.copy(), H.copy())
    assert chain1.tobytes() == chain2.tobytes() and rsum1.tobytes() == rsum2.tobytes()
    assert all(np.array_equal(a, b) for a, b in zip(sets1, sets2))


# ----------------------------------------------------------------- bad input
def test_bad_cell_size_raises():
    t = tools(3, (), "grid")
    for cell in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="cell"):
            t.grid.build(t.x, 20, cell)


def test_support_over_half_periodic_box_raises():
    rng = np.random.default_rng(0)
    x, H = uniform(rng, 20, 3)
    t = tools(3, (1.0, 0.0, 0.8), "grid")
    t.load(x, H)
    t.grid.build(t.x, 20, 0.4)  # exactly half of the 0.8 axis: allowed
    with pytest.raises(ValueError, match="axis 2"):
        t.grid.build(t.x, 20, 0.41)
    with pytest.raises(ValueError, match="axis 0"):
        t.grid.build(t.x, 20, 0.6)
    t = tools(3, (1.0, 1.0, 1.0), "grid")
    with pytest.raises(ValueError, match="half the periodic box"):
        t.grid.build(t.x, 20, 0.51)
    t = tools(3, (), "grid")
    t.load(x, H)
    t.grid.build(t.x, 20, 10.0)  # open axes: any size


def test_search_support_over_half_periodic_box_raises():
    """The largest support must fit half the periodic box in the multi-level search too."""
    rng = np.random.default_rng(1)
    x, H = uniform(rng, 100, 3)
    x[:, 1:] *= 0.6
    H = np.minimum(H, 0.25)
    H[7] = 0.31  # > 0.6 / 2
    t = tools(3, (0.0, 0.6, 0.6))
    t.load(x, H)
    with pytest.raises(ValueError, match="half the periodic box"):
        t.search.rebuild(t.x, len(x), t.h, SCALE)
        t.search.check()


def test_search_accepts_supports_up_to_half_the_box():
    rng = np.random.default_rng(2)
    x, H = uniform(rng, 200, 3)
    x[:, 1:] *= 0.6
    H = np.minimum(H, 0.2)
    H[5] = 0.299  # < 0.6 / 2: valid
    check_against_brute_force(x, H, (0.0, 0.6, 0.6))
