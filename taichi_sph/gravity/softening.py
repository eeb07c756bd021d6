"""Gravitational softening: the field of a kernel-shaped (smeared) point mass.

Following Benz (1986) each particle is a mass distribution shaped like its SPH
kernel, so particle i feels ``G M_j(r_ij) / r_ij^2`` from particle j, where
``M_j(r)`` is j's mass inside radius r (docs/physics.md sections 1 and 3).

Every softening here is a small class with

* ``name`` -- ``"cubic_spline"`` or ``"exponential"``;
* ``accel_over_r(r, h)`` -- a ``@ti.func`` giving |g| / r per unit ``G m``,
  so that the acceleration of a test particle at separation vector ``r_vec``
  (pointing from the source to the test particle) is
  ``a = -G m * accel_over_r(r, h) * r_vec``; it is finite at r = 0;
* ``potential(r, h)`` -- a ``@ti.func`` giving phi per unit ``G m`` (so
  ``phi = G m * potential(r, h)``, negative, -1/r far away);
* ``pair(r, ir, ih, T)`` -- both at once from r, 1/r and 1/h in float type
  ``T`` (every literal is cast to it, so f32 pair arithmetic stays f32 in an
  f64 run), branch-free (all branches evaluated and blended with
  ``ti.select``) so that a loop over pairs vectorises on the CPU; this is what
  :class:`~taichi_sph.gravity.direct.DirectGravity` calls;
* ``support`` -- the separation, in units of h, beyond which ``pair`` is
  exactly Newtonian (2 for the spline; 50 for the exponential kernel, where
  its e^-x terms are dropped);
* ``accel_over_r_np`` / ``potential_np`` -- the same in numpy float64, for
  tests and references.

Both need h > 0 (h is the SPH smoothing length: kernel support 2h for the
cubic spline, scale length of e^-r/h for the exponential kernel). They work
in any units: they return 1/length^3 and 1/length.

References
----------
* Cubic spline (M4, Monaghan & Lattanzio 1985) mass distribution:
  Hernquist & Katz (1989, ApJS 70, 419), Price & Monaghan (2007, MNRAS 374,
  1347); closed forms f(q), psi(q) as listed in docs/physics.md sec. 3.
* Exponential kernel W = e^-x / (8 pi h^3), x = r/h (Wood 1981; Benz 1986):
  M(r)/m = 1 - e^-x (1 + x + x^2/2), phi = -(G m / r)(1 - e^-x (1 + x/2)),
  phi(0) = -G m / (2 h) (docs/physics.md sec. 3).
"""
# (no "from __future__ import annotations": Taichi 1.7 needs real annotation objects)

import math

import numpy as np
import taichi as ti

from ..kernels.exponential import exp_neg, precision_of

__all__ = [
    "CubicSplineSoftening",
    "ExponentialSoftening",
    "SOFTENINGS",
    "get_softening",
    "cubic_spline_f",
    "cubic_spline_psi",
    "exponential_mass_fraction",
    "exponential_psi",
    "exponential_series_plan",
]

# --------------------------------------------------------------------------
# Cubic spline (Hernquist & Katz 1989; Price & Monaghan 2007; docs/physics.md sec. 3)
# g = -(G m / h^2) f(q) r_hat, phi = (G m / h) psi(q), q = r / h, support 2h:
#   0<=q<1: f = 4/3 q - 6/5 q^3 + 1/2 q^4
#           psi = 2/3 q^2 - 3/10 q^4 + 1/10 q^5 - 7/5
#   1<=q<2: f = 8/3 q - 3 q^2 + 6/5 q^3 - 1/6 q^4 - 1/(15 q^2)
#           psi = 4/3 q^2 - q^3 + 3/10 q^4 - 1/30 q^5 - 8/5 + 1/(15 q)
#   q>=2  : f = 1/q^2, psi = -1/q
# accel_over_r = f(q) / (h^2 r) = (f(q)/q) / h^3: the 1/(15 q^2) term becomes
# 1/(15 q^3) h^-3 = (1/15) / r^3, so only 1/h and 1/r^3 are needed.
# --------------------------------------------------------------------------


def cubic_spline_f(q):
    """Price & Monaghan (2007) / docs/physics.md sec. 3 force shape f(q) (numpy, float64)."""
    q = np.asarray(q, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        inner = q * (4.0 / 3.0 + q * q * (-1.2 + 0.5 * q))
        outer = q * (8.0 / 3.0 + q * (-3.0 + q * (1.2 - q / 6.0))) - 1.0 / (15.0 * q * q)
        far = 1.0 / (q * q)
    return np.where(q < 1.0, inner, np.where(q < 2.0, outer, far))


def cubic_spline_psi(q):
    """Price & Monaghan (2007) / docs/physics.md sec. 3 potential shape psi(q) (numpy, float64)."""
    q = np.asarray(q, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        q2 = q * q
        inner = q2 * (2.0 / 3.0 + q2 * (-0.3 + 0.1 * q)) - 1.4
        outer = q2 * (4.0 / 3.0 + q * (-1.0 + q * (0.3 - q / 30.0))) - 1.6 + 1.0 / (15.0 * q)
        far = -1.0 / q
    return np.where(q < 1.0, inner, np.where(q < 2.0, outer, far))


@ti.data_oriented
class Softening:
    """A kernel-shaped mass: subclasses give ``pair(r, 1/r, 1/h, T) -> (|g|/r, phi)`` per unit G m."""

    @property
    def real(self):
        """The Taichi float type of the running backend's particle fields."""
        from .. import backend

        return backend.current().real

    @ti.func
    def accel_over_r(self, r, h):
        """|g| / r per unit G m, finite at r = 0 (in the run's precision)."""
        T = self.real
        g, _ = self.pair(r, 1.0 / r, 1.0 / h, T)
        return g

    @ti.func
    def potential(self, r, h):
        """phi per unit G m (finite at r = 0; in the run's precision)."""
        T = self.real
        _, phi = self.pair(r, 1.0 / r, 1.0 / h, T)
        return phi


@ti.data_oriented
class CubicSplineSoftening(Softening):
    """Field of an M4 cubic-spline mass (support 2h); see the module docstring."""

    name = "cubic_spline"
    support = 2.0  # in units of h; beyond it the field is exactly Newtonian

    @ti.func
    def pair(self, r, ir, ih, T: ti.template()):
        """(accel_over_r, potential) per unit G m from r, 1/r and 1/h, in float type ``T``.

        Price & Monaghan (2007) / docs/physics.md sec. 3 with accel_over_r =
        (f(q)/q)/h^3 and potential = psi(q)/h; in 1 <= q < 2 the 1/(15 q^2) term
        of f becomes (1/15)/r^3 and the 1/(15 q) term of psi (1/15)/r. Written
        with selects (every branch is evaluated and blended) so the caller's
        pair loop vectorises; only non-selected lanes can be infinite (r = 0).
        """
        ih3 = ih * ih * ih
        ir3 = ir * ir * ir
        q = r * ih
        q2 = q * q
        near = q < T(1.0)
        mid = q < T(2.0)
        # 0 <= q < 1: f/q = 4/3 - 6/5 q^2 + 1/2 q^3;  psi = 2/3 q^2 - 3/10 q^4 + 1/10 q^5 - 7/5
        g_in = (T(4.0 / 3.0) + q2 * (T(-1.2) + T(0.5) * q)) * ih3
        p_in = (q2 * (T(2.0 / 3.0) + q2 * (T(-0.3) + T(0.1) * q)) - T(1.4)) * ih
        # 1 <= q < 2: f/q = 8/3 - 3 q + 6/5 q^2 - 1/6 q^3 - 1/(15 q^3)
        #             psi = 4/3 q^2 - q^3 + 3/10 q^4 - 1/30 q^5 - 8/5 + 1/(15 q)
        g_mid = (T(8.0 / 3.0) + q * (T(-3.0) + q * (T(1.2) - q * T(1.0 / 6.0)))) * ih3 - T(1.0 / 15.0) * ir3
        p_mid = (q2 * (T(4.0 / 3.0) + q * (T(-1.0) + q * (T(0.3) - q * T(1.0 / 30.0)))) - T(1.6)) * ih + T(1.0 / 15.0) * ir
        # q >= 2: Newtonian, f = 1/q^2, psi = -1/q
        g = ti.select(near, g_in, ti.select(mid, g_mid, ir3))
        phi = ti.select(near, p_in, ti.select(mid, p_mid, -ir))
        return g, phi

    @staticmethod
    def accel_over_r_np(r, h):
        """numpy float64 version of :meth:`accel_over_r`."""
        r = np.asarray(r, dtype=np.float64)
        h = np.asarray(h, dtype=np.float64)
        q = r / h
        with np.errstate(divide="ignore", invalid="ignore"):
            inner = (4.0 / 3.0 + q * q * (-1.2 + 0.5 * q)) / h**3
            outer = (8.0 / 3.0 + q * (-3.0 + q * (1.2 - q / 6.0))) / h**3 - 1.0 / (15.0 * r**3)
            far = 1.0 / r**3
        return np.where(q < 1.0, inner, np.where(q < 2.0, outer, far))

    @staticmethod
    def potential_np(r, h):
        """numpy float64 version of :meth:`potential`."""
        r = np.asarray(r, dtype=np.float64)
        h = np.asarray(h, dtype=np.float64)
        return cubic_spline_psi(r / h) / h

    
# --------------------------------------------------------------------------
# Exponential kernel of Wood (1981), used by Benz (1986) (docs/physics.md sec. 3).
# x = r/h:  M(r)/m = 1 - e^-x (1 + x + x^2/2)  (the regularised lower incomplete
# gamma function P(3, x)), phi = -(G m / r) (1 - e^-x (1 + x/2)).
#
# Both bracketed differences cancel catastrophically as x -> 0 (M/m ~ x^3/6, the
# potential bracket ~ x/2), so below a cutoff x_s we use their Maclaurin series,
# obtained from e^-x = sum (-x)^k / k!:
#   S(x) = (M/m) / x^3 = 1/2 sum_{k>=0} (-x)^k / (k! (k + 3))
#        = 1/6 - x/8 + x^2/20 - x^3/72 + ...
#   T(x) = (1 - e^-x (1 + x/2)) / x = sum_{k>=0} (-x)^k (1 - k) / (2 (k + 1)!)
#        = 1/2 - x^2/12 + x^3/24 - x^4/80 + ...
# so accel_over_r = S(x) / h^3 and potential = -T(x) / h.
# The cutoff is 0.5 in float64 (direct formula loses at most ~70 ulp at x = 0.5)
# and 1.0 in float32 (~12 ulp at x = 1); the number of series terms is chosen so
# the truncation error (alternating series: below the first omitted term) is
# under half an ulp of the leading coefficient at x_s.
# Beyond x = 50 the e^-x terms are below 1e-19 relative and are dropped, which
# also keeps x^2 e^-x from producing inf * 0 for huge x.
# --------------------------------------------------------------------------

_EXP_FAR = 50.0


def _series_terms(coef, x_cut: float, eps: float, lead: float) -> int:
    """Smallest K such that |coef(K)| x_cut^K < eps/2 * lead (and the next one too)."""
    k = 1
    while not (abs(coef(k)) * x_cut**k < 0.5 * eps * lead and abs(coef(k + 1)) * x_cut ** (k + 1) < 0.5 * eps * lead):
        k += 1
    return k


def _mass_coef(k: int) -> float:
    """Coefficient of (-x)^k in S(x) = (M/m)/x^3."""
    return 0.5 / (math.factorial(k) * (k + 3))


def _pot_coef(k: int) -> float:
    """Coefficient of (-x)^k in T(x) = (1 - e^-x (1 + x/2))/x."""
    return (1.0 - k) / (2.0 * math.factorial(k + 1))


def exponential_series_plan(precision: str = "f64") -> dict:
    """Cutoff x_s and Maclaurin coefficients used below x_s for a float precision."""
    if precision == "f64":
        x_cut, eps = 0.5, 2.0**-52
    elif precision == "f32":
        x_cut, eps = 1.0, 2.0**-23
    else:
        raise ValueError(f"precision={precision!r}: allowed values are f64, f32")
    k_m = _series_terms(_mass_coef, x_cut, eps, 1.0 / 6.0)
    k_p = _series_terms(_pot_coef, x_cut, eps, 0.5)
    return {
        "x_cut": x_cut,
        "mass": [_mass_coef(k) for k in range(k_m)],
        "pot": [_pot_coef(k) for k in range(k_p)],
    }


def _horner_np(coefs, y):
    s = np.zeros_like(y)
    for c in reversed(coefs):
        s = s * y + c
    return s


_PLAN64 = exponential_series_plan("f64")


def _exp_S_np(x):
    """(M/m)/x^3 for the exponential kernel, numpy float64."""
    x = np.asarray(x, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        series = _horner_np(_PLAN64["mass"], -x)
        direct = (1.0 - np.exp(-x) * (1.0 + x * (1.0 + 0.5 * x))) / x**3
        far = 1.0 / x**3
    return np.where(x < _PLAN64["x_cut"], series, np.where(x < _EXP_FAR, direct, far))


def _exp_T_np(x):
    """(1 - e^-x (1 + x/2))/x for the exponential kernel, numpy float64."""
    x = np.asarray(x, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        series = _horner_np(_PLAN64["pot"], -x)
        direct = (1.0 - np.exp(-x) * (1.0 + 0.5 * x)) / x
        far = 1.0 / x
    return np.where(x < _PLAN64["x_cut"], series, np.where(x < _EXP_FAR, direct, far))


def exponential_mass_fraction(x):
    """M(r)/m = 1 - e^-x (1 + x + x^2/2), x = r/h (Wood 1981 kernel; docs/physics.md sec. 3)."""
    x = np.asarray(x, dtype=np.float64)
    return x**3 * _exp_S_np(x)


def exponential_psi(x):
    """phi h / (G m) = -(1 - e^-x (1 + x/2)) / x, -1/2 at x = 0 (docs/physics.md sec. 3)."""
    return -_exp_T_np(x)


@ti.data_oriented
class ExponentialSoftening(Softening):
    """Field of a Wood (1981) exponential-kernel mass; see the module docstring."""

    name = "exponential"
    support = _EXP_FAR  # in units of h; beyond it pair() is exactly Newtonian

    @staticmethod
    def _plan(key: str, T):
        # The series of the pair arithmetic's precision: a float or a tuple.
        value = exponential_series_plan(precision_of(T))[key]
        return tuple(value) if isinstance(value, list) else value

    @ti.func
    def pair(self, r, ir, ih, T: ti.template()):
        """(accel_over_r, potential) per unit G m from r, 1/r and 1/h, in float type ``T``.

        accel_over_r = (M(r)/m)/r^3, potential = -(1 - e^-x (1 + x/2))/r
        (docs/physics.md sec. 3), by the Maclaurin series S(x)/h^3 and -T(x)/h below
        x_s, the closed forms up to x = 50 and Newton beyond. All three are
        evaluated and blended with selects, and e^-x comes from the
        vectorisable :func:`exp_neg`, so the caller's pair loop vectorises
        (``ti.exp`` is a scalar libm call on the CPU: about 8x slower).
        """
        mass_c = ti.static(self._plan("mass", T))
        pot_c = ti.static(self._plan("pot", T))
        x = r * ih
        y = -x
        s = T(0.0)
        for k in ti.static(range(len(mass_c) - 1, -1, -1)):
            s = s * y + T(mass_c[k])
        t = T(0.0)
        for k in ti.static(range(len(pot_c) - 1, -1, -1)):
            t = t * y + T(pot_c[k])
        xe = ti.min(x, T(_EXP_FAR))  # keeps exp_neg in range and inf * 0 out of unused lanes
        e = exp_neg(xe, T)
        ir3 = ir * ir * ir
        one = T(1.0)
        g_direct = (one - e * (one + xe * (one + T(0.5) * xe))) * ir3
        p_direct = -(one - e * (one + T(0.5) * xe)) * ir
        near = x < T(ti.static(self._plan("x_cut", T)))
        mid = x < T(_EXP_FAR)
        g = ti.select(near, s * (ih * ih * ih), ti.select(mid, g_direct, ir3))
        phi = ti.select(near, -t * ih, ti.select(mid, p_direct, -ir))
        return g, phi

    @staticmethod
    def accel_over_r_np(r, h):
        """numpy float64 version of :meth:`accel_over_r`."""
        h = np.asarray(h, dtype=np.float64)
        return _exp_S_np(np.asarray(r, dtype=np.float64) / h) / h**3

    @staticmethod
    def potential_np(r, h):
        """numpy float64 version of :meth:`potential`."""
        h = np.asarray(h, dtype=np.float64)
        return -_exp_T_np(np.asarray(r, dtype=np.float64) / h) / h


SOFTENINGS = {
    CubicSplineSoftening.name: CubicSplineSoftening,
    ExponentialSoftening.name: ExponentialSoftening,
}


def get_softening(name: str):
    """A softening object by name: ``"cubic_spline"`` or ``"exponential"``."""
    try:
        return SOFTENINGS[name]()
    except KeyError:
        raise ValueError(f"softening={name!r}: allowed values are {', '.join(SOFTENINGS)}") from None
