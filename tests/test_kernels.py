"""SPH smoothing kernels (taichi_sph.kernels) evaluated through Taichi.

For every kernel in KERNELS and d = 1, 2, 3: normalisation (W integrates to 1
over its support with the d-dimensional radial measure), dW/dr and dW/dh
against central finite differences of W, and compact support. The ti.funcs are
evaluated by one small kernel that takes numpy arrays of r values.
"""
import numpy as np
import pytest
import taichi as ti

from taichi_sph import backend
from taichi_sph.kernels import KERNELS, make_kernel
from taichi_sph.kernels.exponential import exp_neg

DIMS = (1, 2, 3)
CASES = [(name, dim) for name in KERNELS for dim in DIMS]
IDS = [f"{name}-{dim}d" for name, dim in CASES]
#: Surface of the unit sphere in d dimensions: the radial measure is S_d r^(d-1) dr.
SPHERE = {1: 2.0, 2: 2.0 * np.pi, 3: 4.0 * np.pi}


def _f64() -> bool:
    return backend.current().precision == "f64"


@ti.kernel
def _eval(k: ti.template(), r: ti.types.ndarray(), h: ti.types.ndarray(), out: ti.types.ndarray()):
    for i in r:
        out[i, 0] = k.w(r[i], h[i])
        out[i, 1] = k.dw_dr(r[i], h[i])
        out[i, 2] = k.dw_dh(r[i], h[i])


def evaluate(kernel, r, h):
    """(W, dW/dr, dW/dh) at arrays r and h (broadcast), computed in Taichi."""
    r, h = np.broadcast_arrays(np.asarray(r, dtype=np.float64), np.asarray(h, dtype=np.float64))
    dtype = backend.current().numpy_real
    r = np.ascontiguousarray(r, dtype=dtype)
    h = np.ascontiguousarray(h, dtype=dtype)
    out = np.zeros((len(r), 3), dtype=dtype)
    _eval(kernel, r, h, out)
    return out[:, 0].astype(np.float64), out[:, 1].astype(np.float64), out[:, 2].astype(np.float64)


@pytest.fixture(scope="module")
def kernels():
    """One kernel object per (name, dim), so each template instance compiles once."""
    return {(name, dim): make_kernel(name, dim) for name, dim in CASES}


@pytest.mark.parametrize("name,dim", CASES, ids=IDS)
@pytest.mark.parametrize("h", [1.0, 0.37, 2.9])
def test_normalisation(kernels, name, dim, h):
    """S_d int_0^{H} W(r, h) r^(d-1) dr = 1, H = support h, by Gauss-Legendre per polynomial piece."""
    k = kernels[name, dim]
    H = k.support * h
    nodes, weights = np.polynomial.legendre.leggauss(40)
    total = 0.0
    # the kernels are piecewise polynomials in q with breaks at integer q: integrate each piece exactly
    edges = np.arange(0.0, k.support + 1e-12, 1.0) * h
    for a, b in zip(edges[:-1], edges[1:]):
        r = 0.5 * (b - a) * nodes + 0.5 * (a + b)
        w, _, _ = evaluate(k, r, h)
        total += 0.5 * (b - a) * np.sum(weights * w * SPHERE[dim] * r ** (dim - 1))
    assert edges[-1] == pytest.approx(H)
    assert abs(total - 1.0) < (1e-6 if _f64() else 1e-5), total


@pytest.mark.parametrize("name,dim", CASES, ids=IDS)
def test_normalisation_trapezoid_cross_check(kernels, name, dim):
    """An independent fine trapezoid quadrature agrees (guards against a broken Gauss set-up)."""
    k = kernels[name, dim]
    r = np.linspace(0.0, k.support * 1.3, 20001)
    w, _, _ = evaluate(k, r, 1.3)
    total = np.trapezoid(w * SPHERE[dim] * r ** (dim - 1), r)
    assert abs(total - 1.0) < 1e-6


def _sample_r(support, n=97):
    """q samples inside the support, away from 0, the break at q = 1 and the edge."""
    q = np.linspace(0.02, support - 0.02, n)
    return q[np.abs(q - 1.0) > 0.01]


@pytest.mark.parametrize("name,dim", CASES, ids=IDS)
@pytest.mark.parametrize("h", [1.0, 0.23, 4.1])
def test_dw_dr_matches_finite_difference(kernels, name, dim, h):
    k = kernels[name, dim]
    r = _sample_r(k.support) * h
    eps = 1e-6 * h if _f64() else 1e-3 * h
    _, dwdr, _ = evaluate(k, r, h)
    wp, _, _ = evaluate(k, r + eps, h)
    wm, _, _ = evaluate(k, r - eps, h)
    numeric = (wp - wm) / (2 * eps)
    scale = np.max(np.abs(dwdr))
    assert scale > 0
    np.testing.assert_allclose(dwdr, numeric, rtol=0, atol=(1e-6 if _f64() else 1e-3) * scale)
    # dW/dr <= 0 everywhere inside the support (monotone kernels)
    assert np.all(dwdr <= 0)


@pytest.mark.parametrize("name,dim", CASES, ids=IDS)
@pytest.mark.parametrize("h", [1.0, 0.23, 4.1])
def test_dw_dh_matches_finite_difference(kernels, name, dim, h):
    k = kernels[name, dim]
    r = np.concatenate([[0.0], _sample_r(k.support)]) * h
    eps = 1e-6 * h if _f64() else 1e-3 * h
    _, _, dwdh = evaluate(k, r, h)
    wp, _, _ = evaluate(k, r, h + eps)
    wm, _, _ = evaluate(k, r, h - eps)
    numeric = (wp - wm) / (2 * eps)
    scale = np.max(np.abs(dwdh))
    assert scale > 0
    np.testing.assert_allclose(dwdh, numeric, rtol=0, atol=(1e-6 if _f64() else 1e-3) * scale)


@pytest.mark.parametrize("name,dim", CASES, ids=IDS)
def test_compact_support(kernels, name, dim):
    k = kernels[name, dim]
    h = 0.7
    H = k.support * h
    outside = np.array([H, H * (1 + 1e-12), H * 1.0001, 1.5 * H, 10 * H, 1e6 * H])
    w, dwdr, dwdh = evaluate(k, outside, h)
    assert np.all(w == 0.0) and np.all(dwdr == 0.0) and np.all(dwdh == 0.0)
    inside = np.array([0.0, 0.1, 0.5, 0.9, 0.999]) * H
    w_in, _, _ = evaluate(k, inside, h)
    assert np.all(w_in > 0.0)
    w_edge, _, _ = evaluate(k, np.array([H * (1 - 1e-4)]), h)
    if name == "exponential":
        # truncated (and renormalised) at q = support: W jumps from f(support) to 0 there, by design
        assert w_edge[0] == pytest.approx(w_in[0] * np.exp(-k.support * (1 - 1e-4)), rel=1e-9)
    else:
        # compactly supported polynomial kernels are continuous at the edge
        assert w_edge[0] < 1e-6 * w_in[0]


@pytest.mark.parametrize("name,dim", CASES, ids=IDS)
def test_scaling_with_h(kernels, name, dim):
    """W(r, h) = h^-d W(r/h, 1)."""
    k = kernels[name, dim]
    q = _sample_r(k.support, 31)
    h = 2.5
    w_h, _, _ = evaluate(k, q * h, h)
    w_1, _, _ = evaluate(k, q, 1.0)
    np.testing.assert_allclose(w_h, w_1 / h**dim, rtol=1e-12 if _f64() else 1e-5)


def test_make_kernel_rejects_unknown_name():
    with pytest.raises(ValueError, match="nosuch"):
        make_kernel("nosuch", 3)
    with pytest.raises(ValueError) as exc:
        make_kernel("gaussian", 2)
    for name in KERNELS:
        assert name in str(exc.value)


def test_make_kernel_rejects_bad_dim():
    with pytest.raises(ValueError):
        make_kernel(next(iter(KERNELS)), 4)


def test_make_kernel_returns_requested():
    for name, cls in KERNELS.items():
        for dim in DIMS:
            k = make_kernel(name, dim)
            assert isinstance(k, cls) and k.dim == dim and k.name == name


@ti.kernel
def _exp_neg(x: ti.types.ndarray(), out: ti.types.ndarray(), T: ti.template()):
    for i in x:
        out[i] = exp_neg(x[i], T)


def test_exp_neg_against_numpy():
    """The exponential kernel's (and softening's) e^-x: a few ulp over the kernel's support, and
    still close to round-off at x = 50 where the softening stops using it."""
    dtype = backend.current().numpy_real
    x = np.concatenate([np.linspace(0.0, 10.0, 20001), np.linspace(10.0, 50.0, 4001)]).astype(dtype)
    out = np.zeros_like(x)
    _exp_neg(x, out, backend.current().real)
    exact = np.exp(-x.astype(np.float64))
    ulps = np.abs(out.astype(np.float64) - exact) / (exact * np.finfo(dtype).eps)
    # relative error in units of the precision's epsilon, by range (measured f64: 1.0, 2.6, 4.1, 23)
    for (a, b), bound in (((0, 1), 1.5), ((1, 5), 3.0), ((5, 10), 6.0), ((10, 50), 32.0)):
        worst = ulps[(x >= a) & (x <= b)].max()
        assert worst <= bound, (a, b, worst)
