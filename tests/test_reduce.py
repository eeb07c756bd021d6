"""taichi_sph/reduce.py: the prefix sum of the counting sorts (hash grid, gravity's source order), both
forms, against numpy.

The blocked form is the one a GPU runs (tests/test_cuda.py's Sedov and gravity runs use it on a lent
GPU); its loops are plain Taichi loops, so it is checked here on the CPU."""
import numpy as np
import pytest
import taichi as ti

from taichi_sph.reduce import SCAN_BLOCK, prefix_sum, scan_blocks

SIZES = [1, 2, SCAN_BLOCK - 1, SCAN_BLOCK, SCAN_BLOCK + 1, 3 * SCAN_BLOCK + 17, 327_681]


@pytest.fixture(scope="module")
def scan():
    cap = max(SIZES)
    a = ti.field(ti.i32, cap)
    partial = ti.field(ti.i32, scan_blocks(cap))

    @ti.kernel
    def run(n: ti.i32, blocked: ti.template()):
        prefix_sum(a, n, partial, blocked)

    def call(values, blocked):
        values = np.asarray(values, dtype=np.int32)
        a.from_numpy(np.pad(values, (0, cap - values.size), constant_values=-7))
        run(values.size, blocked)
        out = a.to_numpy()
        assert np.all(out[values.size:] == -7)  # nothing beyond n is touched
        return out[: values.size]

    return call


@pytest.mark.parametrize("blocked", [False, True])
@pytest.mark.parametrize("n", SIZES)
def test_prefix_sum_matches_numpy(scan, n, blocked):
    values = np.random.default_rng(n).integers(0, 5, n)
    np.testing.assert_array_equal(scan(values, blocked), np.cumsum(values))


def test_scan_blocks_covers_every_block():
    assert scan_blocks(0) == 1 and scan_blocks(SCAN_BLOCK) == 1 and scan_blocks(SCAN_BLOCK + 1) == 2
