"""The particle store's host transfers: ``read``/``write`` (one kernel per group of fields) copy exactly
what Taichi's per-field ``to_numpy``/``from_numpy`` copy, for scalar, vector and integer fields, in
groups larger than one kernel takes, leaving the entries beyond the rows written alone."""
import numpy as np
import pytest

from taichi_sph import backend
from taichi_sph.particles import FIELD_SPECS, TRANSFER_GROUP, ParticleStore


@pytest.fixture(scope="module")
def store():
    backend.init()
    names = list(FIELD_SPECS)  # every kind, more fields than one transfer kernel takes
    assert len(names) > TRANSFER_GROUP
    return ParticleStore(40, 3, names)


def random_arrays(store, rows, rng):
    out = {}
    for name in store.fields:
        shape, dtype = store.layout(name)
        shape = (rows, *shape[1:])
        out[name] = rng.integers(-1000, 1000, shape).astype(dtype) if dtype.kind == "i" else rng.normal(size=shape).astype(dtype)
    return out


def test_write_then_read_is_exact_and_matches_to_numpy(store):
    rng = np.random.default_rng(3)
    store.load(random_arrays(store, 40, rng))
    before = {k: f.to_numpy() for k, f in store.fields.items()}
    part = random_arrays(store, 25, rng)
    store.write(part, 25)
    got = store.read(rows=40)
    assert set(got) == set(store.fields)
    for name, field in store.fields.items():
        whole = field.to_numpy()
        assert got[name].dtype == whole.dtype and got[name].shape == whole.shape, name
        assert np.array_equal(got[name], whole), name
        assert np.array_equal(whole[:25], part[name]), name  # the rows written
        assert np.array_equal(whole[25:], before[name][25:]), name  # the rest untouched
    store.n = 25
    sub = store.export(("x", "id", "m"))
    assert list(sub) == ["x", "id", "m"] and sub["x"].shape == (25, 3)
    assert np.array_equal(sub["id"], part["id"])


def test_write_refuses_wrong_row_counts(store):
    with pytest.raises(ValueError, match="'m' has 3 rows, expected 4"):
        store.write({"m": np.ones(3)}, 4)
