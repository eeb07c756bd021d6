"""Sedov-Taylor point blast in a uniform, cold medium (planar, cylindrical, spherical).

Energy E is released at t = 0 at the origin of a medium of density rho0 and
zero pressure; ideal gas with ratio of specific heats gamma.  dim = 1, 2, 3 is
the geometry index j of Kamm & Timmes (planar, cylindrical, spherical); in 1D
the blast is symmetric about x = 0 and E is the energy of the whole slab
(both sides), in 2D the energy per unit length; r >= 0 is |x|, the cylindrical
or the spherical radius.

Shock radius (Sedov 1959, "Similarity and Dimensional Methods in Mechanics",
ch. IV; docs/physics.md sec. 8):

    R(t) = xi0 (E t^2 / rho0)^(1/(d+2)),   Rdot = 2 R / ((d + 2) t).

Strong-shock (Rankine-Hugoniot) post-shock state, docs/physics.md sec. 8:
rho2 = (gamma+1)/(gamma-1) rho0, v2 = 2 Rdot/(gamma+1), p2 = 2 rho0 Rdot^2/(gamma+1).

Profile: the closed-form similarity solution in the form of J. R. Kamm and
F. X. Timmes, "On efficient generation of numerically robust Sedov solutions",
LA-UR-07-2849 (2007), cited as KT, with density exponent omega = 0:
constants a, b, c, d, e (KT eqs. 33-37), exponents alpha0..alpha5 (KT eqs.
42-47), the shock and origin values V2 = 4/((j+2)(gamma+1)), V0 = 2/((j+2) gamma)
of the similarity variable V (KT eqs. 18-19), and (KT eqs. 38-41)

    x1 = a V,  x2 = b (c V - 1),  x3 = d (1 - e V),  x4 = b (1 - c V / gamma),
    lambda = r/R = x1^-alpha0 x2^-alpha2 x3^-alpha1,
    v/v2 = x1 lambda,  rho/rho2 = x2^alpha3 x3^alpha4 x4^alpha5,
    p/p2 = x1^(alpha0 j) x3^(alpha4 - 2 alpha1) x4^(1 + alpha5).

The solution is evaluated in logarithms with ln x2 (or ln x4 on the vacuum
branch, below) as parameter, so the profile keeps full relative accuracy near
the centre, where rho ~ r^(j/(gamma-1)); lambda(r) is inverted by bisection.

The KT equation numbers are quoted from memory and were not checked against
the report; the formulas themselves are verified in tests/test_exact_solutions.py
against an independent integration of the similarity ODEs, against mass and
energy conservation, and against the xi0 values of docs/physics.md sec. 8.

xi0 is computed (not tabulated) from the energy integral (KT sec. 3 evaluates
the same integral in the variable V; it is written directly here):

    E = sigma_j rho0 R^(j+2) / t^2 * 8 / ((j+2)^2 (gamma+1)(gamma-1))
        * int_0^1 (g f^2 + h) lambda^(j-1) dlambda,

with sigma_j = 2, 2 pi, 4 pi (j = 1, 2, 3) and f, g, h the normalised velocity,
density and pressure above; so xi0 = (E t^2 / (rho0 R^(j+2)))^(-1/(j+2)) at E = rho0 = t = 1.

Branches of the closed form (KT sec. 2, with omega = 0 and KT's critical
density exponents w1 = (3j - 2 + gamma (2 - j))/(gamma + 1)):

* standard (all gamma for j = 1, 2; gamma < 7 for j = 3): V in [V0, V2],
  parameter ln x2;
* singular (j = 3, gamma = 7, i.e. omega = w1): the power law v/v2 = lambda,
  rho/rho2 = lambda^(j-2), p/p2 = lambda^j (KT sec. 2, "singular case");
* vacuum (j = 3, gamma > 7, omega > w1): same functions, V in [V2, Vv] with
  Vv = 2/(j+2) the edge of a central vacuum (x4 = 0), parameter ln x4.

At gamma = 2 the exponents alpha4 and alpha5 diverge (their limit is an
exponential); there the module integrates the similarity ODEs of mass,
momentum and entropy conservation (Sedov 1959 ch. IV; written out in
:func:`_ode_rhs`) from the shock inwards with scipy.integrate.solve_ivp.  The
same ODE solution is used in the tests as an independent check of the closed form.

Units: any consistent set (dimensionless in the verification scenes).
"""
from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["sedov_xi0", "sedov_shock_radius", "sedov_profile"]


def _sigma(dim: int) -> float:
    """Measure of the unit 'sphere': dV = sigma_j r^(j-1) dr (1D: both sides of x = 0)."""
    return {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}[dim]


def _check(gamma: float, dim: int) -> tuple[float, int]:
    gamma = float(gamma)
    if dim not in (1, 2, 3):
        raise ValueError(f"dim must be 1, 2 or 3, got {dim}")
    if not gamma > 1.0:
        raise ValueError(f"gamma must be > 1, got {gamma}")
    return gamma, int(dim)


# ---------------------------------------------------------------------------
# closed form, Kamm & Timmes (2007), omega = 0
# ---------------------------------------------------------------------------

_SINGULAR_EPS = 1e-5


@functools.lru_cache(maxsize=64)
def _kt_constants(gamma: float, j: int):
    """KT eqs. 33-37 (a..e), 42-47 (alpha0..alpha5), 18-19 (V0, V2), omega = 0.

    ``branch`` is "standard" (KT sec. 2: V runs from V0 at the centre to V2 at
    the shock; parameter q = ln x2), "vacuum" (j = 3, gamma > 7, i.e. omega = 0
    above KT's w1 = (3j - 2 + gamma (2 - j))/(gamma + 1): V runs from V2 at the
    shock to Vv = 2/(j + 2) at the edge of a central vacuum, where x4 = 0;
    parameter q = ln x4) or "singular" (j = 3, gamma = 7, omega = w1: KT's
    power-law solution v/v2 = lambda, rho/rho2 = lambda^(j-2), p/p2 = lambda^j).
    Returns None at gamma = 2, where alpha4 and alpha5 diverge (ODE fallback).
    """
    w = 0.0
    j2w = j + 2.0 - w
    denom2 = 2.0 * (gamma - 1.0) + j - gamma * w
    denom3 = j * (2.0 - gamma) - w
    denom_d = j2w * (gamma + 1.0) - 2.0 * (2.0 + j * (gamma - 1.0))  # = 3j - 2 + gamma (2 - j)
    if abs(denom_d) < _SINGULAR_EPS:
        return dict(branch="singular", gamma=gamma, j=j, lam_min=0.0)
    if abs(denom3) < _SINGULAR_EPS:
        return None
    a = 0.25 * j2w * (gamma + 1.0)
    b = (gamma + 1.0) / (gamma - 1.0)
    c = 0.5 * j2w * gamma
    d = j2w * (gamma + 1.0) / denom_d
    e = 0.5 * (2.0 + j * (gamma - 1.0))
    al0 = 2.0 / j2w
    al2 = -(gamma - 1.0) / denom2
    al1 = j2w * gamma / (2.0 + j * (gamma - 1.0)) * (2.0 * (j * (2.0 - gamma) - w) / (gamma * j2w**2) - al2)
    al3 = (j - w) / denom2
    al4 = j2w * (j - w) * al1 / denom3
    al5 = (w * (gamma + 1.0) - 2.0 * j) / denom3
    v0 = 2.0 / (j2w * gamma)
    v2 = 4.0 / (j2w * (gamma + 1.0))
    vv = 2.0 / j2w
    K = dict(a=a, b=b, c=c, d=d, e=e, al0=al0, al1=al1, al2=al2, al3=al3, al4=al4, al5=al5,
             v0=v0, v2=v2, vv=vv, gamma=gamma, j=j)
    # x1, x3, x4 > 0 on [V0, V2] (x3 and x4 are linear in V and equal 1 at V2)
    if d * (1.0 - e * v0) > 0.0:
        K.update(branch="standard", lam_min=0.0)
    else:
        # x2 > 0 and x3 > 0 on [V2, Vv], x4 -> 0 at Vv
        assert d * (1.0 - e * vv) > 0.0 and b * (c * vv - 1.0) > 0.0, (gamma, j)
        K.update(branch="vacuum")
        K["lam_min"] = float(np.exp(_kt_ln_lambda(-np.inf, K)))
    return K


def _kt_logs(q, K):
    """ln x1, ln x2, ln x3, ln x4 (KT eqs. 38-41) at parameter q (ln x2 or ln x4, see _kt_constants)."""
    q = np.asarray(q, dtype=float)
    if K["branch"] == "standard":
        V = (1.0 + np.exp(q) / K["b"]) / K["c"]
        lx2 = q
        lx4 = np.log(K["b"] * (1.0 - K["c"] * V / K["gamma"]))
    else:
        V = K["gamma"] * (1.0 - np.exp(q) / K["b"]) / K["c"]
        lx2 = np.log(K["b"] * (K["c"] * V - 1.0))
        lx4 = q
    lx1 = np.log(K["a"] * V)
    lx3 = np.log(K["d"] * (1.0 - K["e"] * V))
    return lx1, lx2, lx3, lx4


def _kt_ln_lambda(q, K):
    lx1, lx2, lx3, _ = _kt_logs(q, K)
    return -K["al0"] * lx1 - K["al2"] * lx2 - K["al1"] * lx3


def _kt_fgh(q, K):
    """(lambda, f = v/v2, g = rho/rho2, h = p/p2) at parameter q (KT eqs. 38-41, omega = 0)."""
    lx1, lx2, lx3, lx4 = _kt_logs(q, K)
    j = K["j"]
    ln_lam = -K["al0"] * lx1 - K["al2"] * lx2 - K["al1"] * lx3
    lam = np.exp(ln_lam)
    f = np.exp(lx1 + ln_lam)
    g = np.exp(K["al3"] * lx2 + K["al4"] * lx3 + K["al5"] * lx4)
    h = np.exp(K["al0"] * j * lx1 + (K["al4"] - 2.0 * K["al1"]) * lx3 + (1.0 + K["al5"]) * lx4)
    return lam, f, g, h


def _kt_dln_lambda_dq(q, K):
    """d ln(lambda)/dq, from lambda = x1^-alpha0 x2^-alpha2 x3^-alpha1."""
    lx1, lx2, lx3, _ = _kt_logs(q, K)
    bc = K["b"] * K["c"]
    if K["branch"] == "standard":  # q = ln x2, dV/dq = x2/(b c)
        dV = np.exp(q) / bc
        return (-K["al0"] * K["a"] / np.exp(lx1) + K["al1"] * K["d"] * K["e"] / np.exp(lx3)) * dV - K["al2"]
    dV = -K["gamma"] * np.exp(q) / bc  # q = ln x4
    return (-K["al0"] * K["a"] / np.exp(lx1) - K["al2"] * bc / np.exp(lx2)
            + K["al1"] * K["d"] * K["e"] / np.exp(lx3)) * dV


def _kt_q_of_lambda(lam, K, n_iter=200):
    """Invert lambda(q) (monotone increasing, lambda(0) = 1) by vectorised bisection."""
    target = np.log(np.clip(lam, 1e-300, 1.0))
    if K["branch"] == "standard":
        # q -> -inf: ln lambda ~ -alpha2 q + C, with -alpha2 > 0
        c_inf = float(_kt_ln_lambda(-700.0, K)) + K["al2"] * (-700.0)
        q_min = min(-1.0, (np.min(target) - c_inf) / (-K["al2"]) - 50.0)
    else:
        q_min = -745.0  # x4 = e^q underflows below; lambda(q_min) = lambda_v to rounding
    q_lo = np.full(target.shape, q_min)
    q_hi = np.zeros(target.shape)
    for _ in range(n_iter):
        mid = 0.5 * (q_lo + q_hi)
        below = _kt_ln_lambda(mid, K) < target
        q_lo = np.where(below, mid, q_lo)
        q_hi = np.where(below, q_hi, mid)
        if np.all(q_hi - q_lo < 1e-15 * np.maximum(1.0, np.abs(q_lo))):
            break
    return 0.5 * (q_lo + q_hi)


def _kt_normalised_profile(lam, K):
    """f, g, h (velocity, density, pressure over their post-shock values) at lambda in [0, 1]."""
    lam = np.asarray(lam, dtype=float)
    j = K["j"]
    if K["branch"] == "singular":
        return lam.copy(), lam ** (j - 2.0), lam**j
    f = np.zeros(lam.shape)
    g = np.zeros(lam.shape)
    h = np.zeros(lam.shape)
    edge = lam <= K["lam_min"]
    if K["branch"] == "standard":
        # lambda = 0: V = V0 (x2 = 0): v = 0, rho = 0 (alpha3 > 0), p = p2 h(V0)
        h[edge] = float(_kt_fgh(-np.inf, K)[3])
    # vacuum branch: lambda <= lambda_v is the central vacuum, f = g = h = 0
    if np.any(~edge):
        q = _kt_q_of_lambda(lam[~edge], K)
        _, f[~edge], g[~edge], h[~edge] = _kt_fgh(q, K)
    return f, g, h


def _kt_integrals(K):
    """int (g f^2 + h) lambda^(j-1) dlambda and int g lambda^(j-1) dlambda over the flow.

    Integrated in q over (-inf, 0]: dlambda = lambda dln(lambda)/dq dq; the
    integrands decay exponentially for q -> -inf.  Singular branch: closed form.
    """
    from scipy.integrate import quad

    j = K["j"]
    if K["branch"] == "singular":
        # g f^2 + h = 2 lambda^j, g = lambda^(j-2)
        return 1.0 / j, 1.0 / (2.0 * j - 2.0)

    def energy(q):
        lam, f, g, h = _kt_fgh(q, K)
        return float((g * f * f + h) * lam**j * _kt_dln_lambda_dq(q, K))

    def mass(q):
        lam, f, g, h = _kt_fgh(q, K)
        return float(g * lam**j * _kt_dln_lambda_dq(q, K))

    i_e = quad(energy, -np.inf, 0.0, epsabs=0.0, epsrel=1e-12, limit=400)[0]
    i_m = quad(mass, -np.inf, 0.0, epsabs=0.0, epsrel=1e-12, limit=400)[0]
    return i_e, i_m


# ---------------------------------------------------------------------------
# similarity ODEs (fallback and independent check)
# ---------------------------------------------------------------------------

def _ode_rhs(gamma, j):
    """Similarity ODEs in s = ln(lambda), lambda = r/R, for

    rho = rho0 G(lambda), v = Rdot U(lambda), p = rho0 Rdot^2 P(lambda), Rdot = delta R/t, delta = 2/(j+2).

    Substituting into the 1D (planar/cylindrical/spherical) Euler equations
    (Sedov 1959 ch. IV; Landau & Lifshitz, Fluid Mechanics, sec. 106):

    continuity: (U - lambda) G' + G (U' + (j-1) U/lambda) = 0
    momentum:   U (delta-1)/delta + (U - lambda) U' + P'/G = 0
    entropy:    2 (delta-1)/delta + (U - lambda) (P'/P - gamma G'/G) = 0

    Solved for U' with W = U - lambda and c^2 = gamma P/G:
    U' = [-U W (delta-1)/delta + (c^2/gamma)(gamma (j-1) U/lambda + 2 (delta-1)/delta)] / (W^2 - c^2).
    State y = (ln G, U, ln P, M, Eint) with M, Eint the mass and energy integrals
    int G lambda^(j-1) dlambda and int (G U^2/2 + P/(gamma-1)) lambda^(j-1) dlambda.
    """
    delta = 2.0 / (j + 2.0)
    k = (delta - 1.0) / delta

    def rhs(s, y):
        lam = math.exp(s)
        G, U, P = math.exp(y[0]), y[1], math.exp(y[2])
        W = U - lam
        c2 = gamma * P / G
        dU = (-U * W * k + (c2 / gamma) * (gamma * (j - 1) * U / lam + 2.0 * k)) / (W * W - c2)
        dlnG = -(dU + (j - 1) * U / lam) / W
        dlnP = gamma * dlnG - 2.0 * k / W
        lj = lam**j
        return [lam * dlnG, lam * dU, lam * dlnP, G * lj, (0.5 * G * U * U + P / (gamma - 1.0)) * lj]

    return rhs


_ODE_S_MIN = math.log(1e-7)


@functools.lru_cache(maxsize=16)
def _ode_solution(gamma: float, j: int):
    """Integrate the similarity ODEs from the shock (lambda = 1) inwards to lambda = 1e-7.

    Shock values (strong-shock jump, docs/physics.md sec. 8): G = (gamma+1)/(gamma-1),
    U = 2/(gamma+1), P = 2/(gamma+1).  Returns (dense solution, energy integral, mass integral).
    """
    from scipy.integrate import solve_ivp

    y0 = [math.log((gamma + 1.0) / (gamma - 1.0)), 2.0 / (gamma + 1.0), math.log(2.0 / (gamma + 1.0)), 0.0, 0.0]
    sol = solve_ivp(_ode_rhs(gamma, j), (0.0, _ODE_S_MIN), y0, method="DOP853",
                    rtol=1e-11, atol=1e-13, dense_output=True)
    if not sol.success:
        raise RuntimeError(f"Sedov similarity ODE integration failed: {sol.message}")
    # integrating downwards gives minus the integrals
    return sol.sol, -float(sol.y[4, -1]), -float(sol.y[3, -1])


# ---------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------

@functools.lru_cache(maxsize=64)
def _energy_integral(gamma: float, dim: int) -> float:
    """eps = int_0^1 (G U^2/2 + P/(gamma-1)) lambda^(j-1) dlambda in the ODE normalisation."""
    K = _kt_constants(gamma, dim)
    if K is not None:
        i_e, _ = _kt_integrals(K)
        # G U^2/2 + P/(gamma-1) = 2/((gamma+1)(gamma-1)) (g f^2 + h)
        return 2.0 / ((gamma + 1.0) * (gamma - 1.0)) * i_e
    return _ode_solution(gamma, dim)[1]


def sedov_xi0(gamma, dim) -> float:
    """Dimensionless constant xi0 in R = xi0 (E t^2/rho0)^(1/(dim+2)).

    From E = sigma_j rho0 R^j Rdot^2 eps with Rdot = 2R/((j+2)t) (see module docstring):
    xi0 = (4 sigma_j eps / (j+2)^2)^(-1/(j+2)).
    """
    gamma, dim = _check(gamma, dim)
    eps = _energy_integral(gamma, dim)
    alpha = 4.0 * _sigma(dim) * eps / (dim + 2.0) ** 2
    return alpha ** (-1.0 / (dim + 2.0))


def sedov_shock_radius(t, E, rho0, gamma, dim):
    """Shock radius R(t) = xi0 (E t^2/rho0)^(1/(dim+2)) (Sedov 1959; docs/physics.md sec. 8)."""
    t = np.asarray(t, dtype=float)
    return sedov_xi0(gamma, dim) * (E * t**2 / rho0) ** (1.0 / (dim + 2.0))


def sedov_profile(r, t, E, rho0, gamma, dim) -> dict:
    """Self-similar Sedov-Taylor profile at radii ``r`` (>= 0) and time ``t`` > 0.

    Returns a dict of arrays shaped like ``r``: density ``rho``, pressure ``p``,
    radial velocity ``v`` and specific internal energy ``u`` = p/((gamma-1) rho)
    (0 where rho = 0, i.e. at r = 0).  Outside the shock (r > R) the medium is
    undisturbed: rho = rho0, p = 0, v = 0.
    """
    gamma, dim = _check(gamma, dim)
    t = float(t)
    if not t > 0.0:
        raise ValueError(f"t must be > 0, got {t}")
    r = np.abs(np.asarray(r, dtype=float))
    R = float(sedov_shock_radius(t, E, rho0, gamma, dim))
    Rdot = 2.0 * R / ((dim + 2.0) * t)
    rho2 = (gamma + 1.0) / (gamma - 1.0) * rho0
    v2 = 2.0 * Rdot / (gamma + 1.0)
    p2 = 2.0 * rho0 * Rdot**2 / (gamma + 1.0)

    rho = np.full(r.shape, float(rho0))
    p = np.zeros(r.shape)
    v = np.zeros(r.shape)
    inside = r <= R
    lam = r[inside] / R
    K = _kt_constants(gamma, dim)
    if K is not None:
        f, g, h = _kt_normalised_profile(lam, K)
        rho[inside] = rho2 * g
        v[inside] = v2 * f
        p[inside] = p2 * h
    else:
        sol = _ode_solution(gamma, dim)[0]
        s = np.log(np.maximum(lam, math.exp(_ODE_S_MIN)))
        y = sol(s)
        # ODE normalisation: rho = rho0 G, v = Rdot U, p = rho0 Rdot^2 P; below lambda = 1e-7
        # the values at 1e-7 are used, with U scaled linearly (U ~ lambda near the centre)
        scale = np.where(lam < math.exp(_ODE_S_MIN), lam / math.exp(_ODE_S_MIN), 1.0)
        rho[inside] = rho0 * np.exp(y[0])
        v[inside] = Rdot * y[1] * scale
        p[inside] = rho0 * Rdot**2 * np.exp(y[2])
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(rho > 0.0, p / ((gamma - 1.0) * np.where(rho > 0.0, rho, 1.0)), 0.0)
    return dict(rho=rho, p=p, v=v, u=u)
