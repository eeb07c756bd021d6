"""Direct-summation softened self-gravity (taichi_sph.gravity).

Closed forms and test values: docs/physics.md sec. 3 (Hernquist & Katz 1989; Price &
Monaghan 2007 for the cubic spline; Wood 1981 / Benz 1986 for the exponential
kernel). Tolerances follow the running precision (TAICHI_SPH_PRECISION).
"""
import math
from decimal import Decimal, getcontext

import numpy as np
import pytest
import taichi as ti

from taichi_sph import backend
from taichi_sph.gravity.direct import DirectGravity, direct_sum_numpy, potential_energy
from taichi_sph.gravity.softening import (
    CubicSplineSoftening,
    ExponentialSoftening,
    cubic_spline_f,
    cubic_spline_psi,
    exponential_mass_fraction,
    exponential_psi,
    get_softening,
)

SOFTENINGS = ("cubic_spline", "exponential")


def _f64() -> bool:
    return backend.current().precision == "f64"


MODES = ("mixed", "f64")


def _tol(mode) -> float:
    """Max relative force/potential error allowed against the float64 reference.

    f64 pair arithmetic in an f64 run: round-off (measured ~1e-14). f32 pair arithmetic (mixed mode,
    or any f32 run): measured max 1.3e-6 on the 400-particle set below (coincident and 1e-9-apart pairs
    included), so 5e-6.
    """
    return 1e-10 if (mode == "f64" and _f64()) else 5e-6


def _fields(n_cap, dim=3):
    real = backend.current().real
    return (
        ti.Vector.field(dim, real, n_cap),
        ti.field(real, n_cap),
        ti.field(real, n_cap),
        ti.Vector.field(dim, real, n_cap),
        ti.field(real, n_cap),
    )


def _load(field, values, n_cap):
    arr = np.zeros((n_cap,) + np.shape(values)[1:])
    arr[: len(values)] = values
    field.from_numpy(arr.astype(backend.current().numpy_real))


# --------------------------------------------------------------------------
# Closed forms (numpy) against docs/physics.md sec. 3 test values and quadrature
# --------------------------------------------------------------------------


def test_cubic_spline_closed_form_values():
    np.testing.assert_allclose(cubic_spline_f([0.3, 1.0, 1.5]), [0.37165, 0.633333, 0.426620], atol=5e-7)
    np.testing.assert_allclose(cubic_spline_psi([0.0, 1.0, 1.5]), [-1.4, -0.933333, -0.664931], atol=5e-7)
    # continuity at q = 1 and 2 (both branches), Newtonian beyond
    for q in (1.0, 2.0):
        for fn in (cubic_spline_f, cubic_spline_psi):
            assert fn(q - 1e-12) == pytest.approx(float(fn(q + 1e-12)), abs=1e-10)
    assert cubic_spline_f(3.0) == pytest.approx(1 / 9) and cubic_spline_psi(3.0) == pytest.approx(-1 / 3)


def test_exponential_closed_form_values():
    np.testing.assert_allclose(exponential_mass_fraction([1.0, 2.0, 5.0]), [0.0803014, 0.3233236, 0.8753480], atol=5e-8)
    assert exponential_psi(1.0) == pytest.approx(-0.4481808, abs=5e-8)
    assert exponential_psi(0.0) == -0.5


def test_softened_forms_match_their_kernels_by_quadrature():
    """f = M(<q)/q^2 with M from integrating 4 pi r^2 W, and psi = -int_q^inf f (force = -dphi/dr)."""
    q = np.linspace(0.0, 2.0, 200001)
    w_cs = np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3, 0.25 * (2 - q) ** 3) / np.pi  # docs/physics.md sec. 2
    dm = 4 * np.pi * q**2 * w_cs
    mass = np.concatenate([[0.0], np.cumsum(0.5 * (dm[1:] + dm[:-1]) * np.diff(q))])
    assert mass[-1] == pytest.approx(1.0, abs=1e-9)
    sel = q > 0.1  # trapezoid error ~ (dq/q)^2 relative
    np.testing.assert_allclose(cubic_spline_f(q[sel]), mass[sel] / q[sel] ** 2, rtol=1e-7)
    f = cubic_spline_f(q)
    tail = np.concatenate([np.cumsum((0.5 * (f[1:] + f[:-1]) * np.diff(q))[::-1])[::-1], [0.0]])
    np.testing.assert_allclose(cubic_spline_psi(q), -0.5 - tail, atol=1e-9)  # psi(2) = -1/2

    x = np.linspace(0.0, 40.0, 400001)
    dm = 4 * np.pi * x**2 * np.exp(-x) / (8 * np.pi)  # Wood (1981) kernel, docs/physics.md sec. 2
    mass = np.concatenate([[0.0], np.cumsum(0.5 * (dm[1:] + dm[:-1]) * np.diff(x))])
    np.testing.assert_allclose(exponential_mass_fraction(x), mass, atol=1e-9)
    g = exponential_mass_fraction(x[1:]) / x[1:] ** 2
    tail = np.concatenate([np.cumsum((0.5 * (g[1:] + g[:-1]) * np.diff(x[1:]))[::-1])[::-1], [0.0]])
    np.testing.assert_allclose(exponential_psi(x[1:]), -1 / 40.0 - tail, atol=1e-8)


def _decimal_exp_forms(x: float):
    """(M/m)/x^3 and (1 - e^-x (1 + x/2))/x in 50-digit decimal arithmetic."""
    getcontext().prec = 50
    d = Decimal(x)
    e = (-d).exp()
    return float((1 - e * (1 + d + d * d / 2)) / d**3), float((1 - e * (1 + d / 2)) / d)


@pytest.mark.parametrize("x", [1e-6, 1e-3, 0.1, 0.49, 0.5, 0.51, 0.99, 1.0, 1.01, 3.0, 20.0, 49.9, 50.1])
def test_exponential_series_against_high_precision(x):
    s_ref, t_ref = _decimal_exp_forms(x)
    soft = ExponentialSoftening()
    assert soft.accel_over_r_np(x, 1.0) == pytest.approx(s_ref, rel=1e-14)
    assert -soft.potential_np(x, 1.0) == pytest.approx(t_ref, rel=1e-14)


# --------------------------------------------------------------------------
# The Taichi @ti.funcs
# --------------------------------------------------------------------------


def _eval_funcs(soft, r, h):
    real = backend.current().real
    n = len(r)
    rf, hf, gf, pf = (ti.field(real, n) for _ in range(4))
    rf.from_numpy(np.asarray(r, dtype=backend.current().numpy_real))
    hf.from_numpy(np.asarray(h, dtype=backend.current().numpy_real))

    @ti.kernel
    def run():
        for i in range(n):
            gf[i] = soft.accel_over_r(rf[i], hf[i])
            pf[i] = soft.potential(rf[i], hf[i])

    run()
    return gf.to_numpy().astype(np.float64), pf.to_numpy().astype(np.float64)


def test_taichi_cubic_spline_funcs():
    h = 0.7
    q = np.array([0.0, 1e-4, 0.3, 0.999, 1.0, 1.5, 1.999, 2.0, 2.5, 7.0])
    g, p = _eval_funcs(CubicSplineSoftening(), q * h, np.full(q.shape, h))
    rtol = 1e-13 if _f64() else 3e-6
    soft = CubicSplineSoftening()
    np.testing.assert_allclose(g, soft.accel_over_r_np(q * h, h), rtol=rtol)
    np.testing.assert_allclose(p, soft.potential_np(q * h, h), rtol=rtol)
    # docs/physics.md test values through the Taichi path: f = accel_over_r * h^2 r, psi = potential * h
    np.testing.assert_allclose((g * h**2 * q * h)[[2, 4, 5]], [0.37165, 0.633333, 0.426620], atol=2e-6)
    np.testing.assert_allclose((p * h)[[0, 4, 5]], [-1.4, -0.933333, -0.664931], atol=2e-6)
    assert g[0] == pytest.approx(4 / 3 / h**3, rel=rtol)  # finite at r = 0


def test_taichi_exponential_funcs():
    h = 0.3
    x = np.array([0.0, 1e-6, 1e-3, 0.1, 0.4999, 0.5001, 0.9999, 1.0, 1.0001, 2.0, 5.0, 20.0, 49.99, 50.01, 80.0])
    g, p = _eval_funcs(ExponentialSoftening(), x * h, np.full(x.shape, h))
    assert g[0] == pytest.approx(1 / 6 / h**3, rel=1e-15 if _f64() else 1e-6)  # finite at r = 0
    assert p[0] == pytest.approx(-0.5 / h, rel=1e-15 if _f64() else 1e-6)  # phi(0) = -G m / (2h)
    s_ref, t_ref = np.array([_decimal_exp_forms(v) for v in x[1:]]).T
    rtol = 3e-14 if _f64() else 2e-6
    np.testing.assert_allclose(g[1:], s_ref / h**3, rtol=rtol)
    np.testing.assert_allclose(p[1:], -t_ref / h, rtol=rtol)
    # docs/physics.md test values: M/m = accel_over_r r^3; phi(1) h / (G m) = -0.4481808
    mass = g * (x * h) ** 3
    np.testing.assert_allclose(mass[[7, 9, 10]], [0.0803014, 0.3233236, 0.8753480], atol=1e-6)
    assert p[7] * h == pytest.approx(-0.4481808, abs=1e-6)


def test_get_softening_rejects_unknown_names():
    assert get_softening("cubic_spline").name == "cubic_spline"
    assert get_softening("exponential").name == "exponential"
    with pytest.raises(ValueError):
        get_softening("plummer")
    with pytest.raises(ValueError):
        DirectGravity(1.0, softening="plummer")


# --------------------------------------------------------------------------
# DirectGravity against brute force
# --------------------------------------------------------------------------


def _naive(x, m, h, G, soft):
    """Explicit double loop, float64: validates direct_sum_numpy itself."""
    n, dim = x.shape
    acc = np.zeros((n, dim))
    pot = np.zeros(n)
    for i in range(n):
        for j in range(n):
            if i != j:
                d = x[i] - x[j]
                r = math.sqrt(d @ d)
                hij = 0.5 * (h[i] + h[j])
                acc[i] -= G * m[j] * float(soft.accel_over_r_np(r, hij)) * d
                pot[i] += G * m[j] * float(soft.potential_np(r, hij))
    return acc, pot


def _random_set(n, seed=3):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.0, 1.0, (n, 3))  # mean spacing ~0.3: many pairs overlap (2h up to 0.6)
    x[1] = x[0]  # a coincident pair: r = 0 must give zero force and a finite potential
    x[3] = x[2] + 1e-9
    m = rng.uniform(0.5, 1.5, n)
    h = rng.uniform(0.05, 0.3, n)
    return x, m, h


@pytest.mark.parametrize("softening", SOFTENINGS)
def test_numpy_reference_equals_naive_loop(softening):
    x, m, h = _random_set(40)
    acc, pot = direct_sum_numpy(x, m, h, 2.5, softening, chunk=7)
    acc0, pot0 = _naive(x, m, h, 2.5, get_softening(softening))
    np.testing.assert_allclose(acc, acc0, rtol=1e-12, atol=1e-12 * np.abs(acc0).max())
    np.testing.assert_allclose(pot, pot0, rtol=1e-12)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("softening", SOFTENINGS)
def test_direct_gravity_matches_brute_force(softening, mode):
    n, cap, G = 400, 409, 2.5
    x, m, h = _random_set(n)
    X, M, H, A, P = _fields(cap)
    _load(X, x, cap)
    _load(M, m, cap)
    _load(H, h, cap)
    A.fill(0.25)  # accumulate ADDS
    P.fill(123.0)  # potential is WRITTEN
    grav = DirectGravity(G, softening=softening, precision=mode)
    grav.accumulate(X, M, H, A, P, n)
    acc_ref, pot_ref = direct_sum_numpy(x, m, h, G, softening)
    acc = A.to_numpy().astype(np.float64)
    pot = P.to_numpy().astype(np.float64)
    tol = _tol(mode)
    scale = np.linalg.norm(acc_ref, axis=1)
    err = np.linalg.norm(acc[:n] - 0.25 - acc_ref, axis=1)
    assert np.max(err / scale) < tol
    assert np.max(np.abs(pot[:n] - pot_ref) / np.abs(pot_ref)) < tol
    np.testing.assert_array_equal(acc[n:], 0.25)  # inactive particles untouched
    np.testing.assert_array_equal(pot[n:], 123.0)
    # acceleration-only path gives the same acceleration
    A.fill(0.0)
    grav.accumulate(X, M, H, A, None, n)
    np.testing.assert_allclose(A.to_numpy()[:n], acc[:n] - 0.25, rtol=0, atol=(1e-14 if (mode == "f64" and _f64()) else tol) * scale.max())
    assert potential_energy(M, P, n) == pytest.approx(0.5 * np.sum(m * pot_ref), rel=tol)
    assert grav.potential_energy(M, P, n) == potential_energy(M, P, n)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("softening", SOFTENINGS)
def test_momentum_conservation(softening, mode):
    """Symmetrised h_ij makes pair forces antisymmetric: sum_i m_i a_i = 0 to round-off (f64 mode);
    in mixed mode the net float32 error is removed (measured 2e-9 without the correction)."""
    n = 500
    x, m, h = _random_set(n, seed=11)
    X, M, H, A, P = _fields(n)
    _load(X, x, n)
    _load(M, m, n)
    _load(H, h, n)
    A.fill(0.0)
    DirectGravity(1.0, softening=softening, precision=mode).accumulate(X, M, H, A, P, n)
    a = A.to_numpy().astype(np.float64)
    total = np.abs((m[:, None] * a).sum(axis=0))
    scale = (m * np.linalg.norm(a, axis=1)).sum()
    assert np.max(total) / scale < (1e-14 if _f64() else 1e-7)


def test_two_dimensional_positions():
    """dim=2: particles in a plane, 3D softened law."""
    n = 60
    rng = np.random.default_rng(5)
    x = rng.uniform(-1, 1, (n, 2))
    m = rng.uniform(0.5, 1.5, n)
    h = rng.uniform(0.1, 0.3, n)
    X, M, H, A, P = _fields(n, dim=2)
    _load(X, x, n)
    _load(M, m, n)
    _load(H, h, n)
    A.fill(0.0)
    DirectGravity(1.0, "cubic_spline", dim=2, precision="f64").accumulate(X, M, H, A, P, n)
    acc_ref, pot_ref = direct_sum_numpy(x, m, h, 1.0, "cubic_spline")
    tol = 1e-10 if _f64() else 2e-5
    np.testing.assert_allclose(A.to_numpy(), acc_ref, rtol=tol, atol=tol * np.abs(acc_ref).max())
    np.testing.assert_allclose(P.to_numpy(), pot_ref, rtol=tol)
    with pytest.raises(ValueError):
        DirectGravity(1.0, dim=3).accumulate(X, M, H, A, P, n)


def test_rejects_n_beyond_fields():
    X, M, H, A, P = _fields(8)
    with pytest.raises(ValueError):
        DirectGravity(1.0).accumulate(X, M, H, A, P, 9)


# --------------------------------------------------------------------------
# Physics checks
# --------------------------------------------------------------------------


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("softening", SOFTENINGS)
def test_large_separation_is_newtonian(softening, mode):
    """Beyond the kernel (r >= 2h spline; e^-r/h negligible) the field is G m / r^2, phi = -G m / r."""
    G, h = 3.0, 0.1
    r = np.array([0.0, 5.0, 10.0, 37.0])  # particle 0 at the origin, the others on the x axis
    m = np.array([2.0, 1e-3, 1e-3, 1e-3])
    n = len(r)
    X, M, H, A, P = _fields(n)
    _load(X, np.stack([r, np.zeros(n), np.zeros(n)], axis=1), n)
    _load(M, m, n)
    _load(H, np.full(n, h), n)
    A.fill(0.0)
    DirectGravity(G, softening=softening, precision=mode).accumulate(X, M, H, A, P, n)
    a = A.to_numpy().astype(np.float64)
    p = P.to_numpy().astype(np.float64)
    rtol = 1e-12 if (mode == "f64" and _f64()) else 1e-6
    # the heavy particle dominates the test particles' field; subtract their mutual pulls exactly
    for k in (1, 2, 3):
        newton = -G * m[0] / r[k] ** 2 - sum(G * m[j] * np.sign(r[k] - r[j]) / (r[k] - r[j]) ** 2 for j in (1, 2, 3) if j != k)
        assert a[k, 0] == pytest.approx(newton, rel=rtol)
        assert a[k, 1] == 0.0 and a[k, 2] == 0.0
        phi = -G * m[0] / r[k] - sum(G * m[j] / abs(r[k] - r[j]) for j in (1, 2, 3) if j != k)
        assert p[k] == pytest.approx(phi, rel=rtol)


@pytest.mark.parametrize("softening", SOFTENINGS)
def test_uniform_sphere_potential_energy(softening):
    """E_pot of a uniform sphere -> -3/5 G M^2 / R (N = 10^4, h = 0.02 R), within 1%."""
    n, G, M_tot, R = 10_000, 1.7, 3.0, 2.0
    rng = np.random.default_rng(2024)
    u = rng.normal(size=(n, 3))
    x = R * (u / np.linalg.norm(u, axis=1)[:, None]) * rng.uniform(0, 1, n)[:, None] ** (1 / 3)
    X, Mf, H, A, P = _fields(n)
    _load(X, x, n)
    Mf.fill(M_tot / n)
    H.fill(0.02 * R)
    A.fill(0.0)
    grav = DirectGravity(G, softening=softening)
    grav.accumulate(X, Mf, H, A, P, n)
    e_pot = grav.potential_energy(Mf, P, n)
    assert e_pot == pytest.approx(-0.6 * G * M_tot**2 / R, rel=0.01)
    # shell theorem: the mean radial pull is G M(<r) / r^2 with this realisation's enclosed mass
    a = A.to_numpy().astype(np.float64)
    rr = np.linalg.norm(x, axis=1)
    order = np.argsort(rr)
    enclosed = np.empty(n)
    enclosed[order] = np.arange(n) * (M_tot / n)
    sel = (rr > 0.2 * R) & (rr < 0.9 * R)
    radial = -(a[sel] * x[sel]).sum(axis=1) / rr[sel]
    assert np.median(radial / (G * enclosed[sel] / rr[sel] ** 2)) == pytest.approx(1.0, abs=0.02)


# --------------------------------------------------------------------------
# Mixed precision, spatial order, target subsets
# --------------------------------------------------------------------------


def _two_bodies(n, offset, seed=7):
    """An impact-like set: a target and an impactor (1/8 of the particles) touching, far from the
    origin by ``offset``, variable h (~40 neighbours)."""
    rng = np.random.default_rng(seed)

    def ball(k, c, r):
        u = rng.normal(size=(k, 3))
        return c + r * u / np.linalg.norm(u, axis=1)[:, None] * rng.uniform(0, 1, k)[:, None] ** (1 / 3)

    x = np.concatenate([ball(n - n // 8, np.zeros(3), 1.0), ball(n // 8, np.array([1.4, 0.6, 0.0]), 0.5)]) + offset
    m = rng.uniform(0.5, 1.5, n) / n
    h = 0.5 * (40 * 4 * np.pi / 3 / n) ** (1 / 3) * rng.uniform(0.7, 1.3, n)
    return x, m, h


@pytest.mark.parametrize("offset", [0.0, 300.0])
def test_mixed_precision_force_error(offset):
    """Mixed mode against the float64 reference on 4,096 particles of two touching bodies, also 300
    radii from the origin (the (hi, lo) split keeps separations accurate): the issue's targets are
    rms <= 1e-6 and max <= 1e-4 relative; measured rms 1.7e-7, max 2.4e-6 (offset 0 and 300;
    the max is where the net pull nearly cancels)."""
    if not _f64():
        pytest.skip("the float64 reference accuracy needs f64 particle fields (TAICHI_SPH_PRECISION=f64)")
    n = 4096
    x, m, h = _two_bodies(n, np.array([offset, -0.5 * offset, 0.0]))
    X, M, H, A, P = _fields(n)
    for f, v in ((X, x), (M, m), (H, h)):
        _load(f, v, n)
    A.fill(0.0)
    DirectGravity(1.0, precision="mixed").accumulate(X, M, H, A, P, n)
    acc_ref, pot_ref = direct_sum_numpy(x, m, h, 1.0)
    err = np.linalg.norm(A.to_numpy() - acc_ref, axis=1) / np.linalg.norm(acc_ref, axis=1)
    assert np.sqrt(np.mean(err**2)) < 5e-7
    assert err.max() < 1e-5
    assert np.max(np.abs(P.to_numpy() - pot_ref) / np.abs(pot_ref)) < 1e-6


@pytest.mark.parametrize("mode", MODES)
def test_particle_order_does_not_change_forces(mode):
    """The sources are sorted internally: a shuffled particle order gives the same forces, to the
    pair precision's round-off (the tile partial sums are formed in the same spatial order)."""
    n = 1500
    x, m, h = _two_bodies(n, np.zeros(3), seed=3)
    perm = np.random.default_rng(0).permutation(n)
    out = []
    for order in (np.arange(n), perm):
        X, M, H, A, P = _fields(n)
        for f, v in ((X, x[order]), (M, m[order]), (H, h[order])):
            _load(f, v, n)
        A.fill(0.0)
        DirectGravity(1.0, precision=mode).accumulate(X, M, H, A, P, n)
        a = np.empty((n, 3))
        a[order] = A.to_numpy()
        out.append(a)
    scale = np.linalg.norm(out[0], axis=1)[:, None]
    assert np.max(np.abs(out[1] - out[0]) / scale) < (1e-13 if (mode == "f64" and _f64()) else 3e-6)


@pytest.mark.parametrize("mode", MODES)
def test_target_subset(mode):
    """targets=: only the listed particles get forces (all are sources): exactly those of the full call
    in f64 mode; in mixed mode those less the full call's momentum correction, one vector for all."""
    n = 700
    x, m, h = _two_bodies(n, np.zeros(3), seed=5)
    X, M, H, A, P = _fields(n)
    for f, v in ((X, x), (M, m), (H, h)):
        _load(f, v, n)
    grav = DirectGravity(1.0, precision=mode)
    A.fill(0.0)
    grav.accumulate(X, M, H, A, P, n)
    full_a, full_p = A.to_numpy(), P.to_numpy()
    chosen = np.array([3, 650, 17, 400, 699], dtype=np.int32)
    targets = ti.field(ti.i32, 8)
    targets.from_numpy(np.concatenate([chosen, np.zeros(3, np.int32)]))
    A.fill(0.0)
    P.fill(-7.0)
    grav.accumulate(X, M, H, A, P, n, targets=targets, n_targets=len(chosen))
    a, p = A.to_numpy(), P.to_numpy()
    if mode == "f64":
        np.testing.assert_array_equal(a[chosen], full_a[chosen])
    else:
        shift = a[chosen] - full_a[chosen]
        # the same vector for all, to the rounding of the accelerations in the field's precision
        ulp = np.finfo(backend.current().numpy_real).eps * np.abs(full_a[chosen]).max()
        np.testing.assert_allclose(shift, np.broadcast_to(shift[0], shift.shape), rtol=0, atol=max(1e-12, 4 * ulp))
        assert np.abs(shift).max() < 1e-6 * np.abs(full_a).max()
    np.testing.assert_array_equal(p[chosen], full_p[chosen])
    rest = np.setdiff1d(np.arange(n), chosen)
    assert np.all(a[rest] == 0.0) and np.all(p[rest] == -7.0)
    with pytest.raises(ValueError):
        grav.accumulate(X, M, H, A, P, n, targets=targets)  # n_targets missing


def test_rejects_unknown_precision():
    with pytest.raises(ValueError, match="gravity_precision"):
        DirectGravity(1.0, precision="f16")


def test_solver_registry_and_interface():
    """The one registered solver implements the interface; Physics names the allowed solvers."""
    from taichi_sph import gravity
    from taichi_sph.physics import Physics

    assert gravity.NAMES == ("direct",) and issubclass(gravity.solver_class("direct"), gravity.GravitySolver)
    assert gravity.SOLVERS == {"direct": DirectGravity}
    with pytest.raises(ValueError, match="gravity_solver='tree': allowed values are direct"):
        Physics(dim=3, hydro=False, gravity_softening="cubic_spline", gravity_solver="tree")
