"""Particle reordering (System.reorder, Physics.reorder_every) changes the memory order, never the physics.

A Sedov run with the store sorted by neighbour-grid cell before every step and one never sorted
end with the same particles (by ID) to round-off; snapshots and ``Simulation.particles`` are in
ID order whatever the store's order. (Resumes across reorders are bit-identical:
tests/test_checkpoint.py, whose runs pass several reorders.)
"""
import h5py
import numpy as np

import taichi_sph as ts
from taichi_sph.io.snapshot import list_snapshots


def _run(every, out):
    sim = ts.Simulation.from_scene("sedov", n=10, t_end=0.02, progress=False)
    sim.system.physics.reorder_every = every
    sim.run(out=out)
    return sim


def test_sorted_and_unsorted_orders_give_the_same_physics(tmp_path):
    plain = _run(0, tmp_path / "plain")
    moved = _run(1, tmp_path / "sorted")
    assert plain.steps == moved.steps > 5
    store_ids = moved.system.p.get("id")
    assert not np.array_equal(store_ids, np.sort(store_ids)), "the store was never reordered"
    assert np.array_equal(plain.system.p.get("id"), np.arange(plain.system.n))
    a, b = plain.particles(), moved.particles()
    assert np.array_equal(a["id"], b["id"]) and np.array_equal(a["id"], np.sort(a["id"]))
    for k in ("x", "v", "u", "h", "rho", "m"):
        scale = np.abs(a[k]).max()
        assert np.abs(a[k] - b[k]).max() <= 1e-12 * scale, k
    # snapshots: ID order, the same data
    for pa, pb in zip(list_snapshots(tmp_path / "plain"), list_snapshots(tmp_path / "sorted")):
        with h5py.File(pa) as fa, h5py.File(pb) as fb:
            ga, gb = fa["PartType0"], fb["PartType0"]
            assert np.array_equal(ga["ParticleIDs"][()], gb["ParticleIDs"][()])
            np.testing.assert_allclose(gb["Coordinates"][()], ga["Coordinates"][()], rtol=0, atol=1e-12)
            np.testing.assert_allclose(gb["Densities"][()], ga["Densities"][()], rtol=1e-12)


def test_reorder_every_is_checked():
    import pytest

    from taichi_sph.eos import IdealGas

    with pytest.raises(ValueError, match="reorder_every"):
        ts.Physics(eos=IdealGas(5 / 3), reorder_every=-1)
