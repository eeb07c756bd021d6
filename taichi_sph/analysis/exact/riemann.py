"""Exact solution of the Riemann problem for the 1D Euler equations, ideal gas.

Reference: E. F. Toro, "Riemann Solvers and Numerical Methods for Fluid
Dynamics", 3rd ed., Springer 2009, chapter 4 (cited below as "Toro"):

* sec. 4.2 and 4.3.1: the pressure function f(p) = f_L(p) + f_R(p) + (u_R - u_L)
  whose root is the star pressure p*, eqs. (4.5)-(4.9); its derivative (4.37);
* sec. 4.3.2: Newton-Raphson iteration for p*, with the initial guesses
  PVRS (4.47), two-rarefaction (4.46) and two-shock (4.48) chosen adaptively;
* sec. 4.4: wave speeds: shocks (4.52), (4.59) via the mass fluxes Q_K (4.20),
  (4.21); rarefaction heads and tails (4.55), (4.56), (4.62), (4.63);
* sec. 4.5: sampling of the solution, incl. the states inside rarefaction fans
  (4.56) (left) and (4.63) (right); star densities behind shocks (4.50),
  (4.57) and behind rarefactions (4.53), (4.60);
* sec. 4.6: vacuum: right vacuum state (4.6.1, eqs. 4.76-4.77), left vacuum
  state (4.6.2, eqs. 4.79-4.80) and generation of vacuum by two strong
  rarefactions (4.6.3, pressure positivity condition (4.82), vacuum fronts
  (4.83)).

Equation numbers are quoted from memory of the 3rd edition and were not
checked against the book; the section numbers are the reliable pointer.  The
numbers the solver produces are checked in tests/test_exact_solutions.py
against Toro's Table 4.3 (exact star states of his tests 1-5), the Sod table
of docs/physics.md sec. 8, and the exact conservation of mass, momentum and energy.

The Newton iteration is safeguarded by bisection on a bracket of the root (f is
monotone increasing and concave, Toro sec. 4.3.1), so it also converges for
strong shocks (pressure ratio 1e5, Toro Table 4.1 test 3) and near vacuum
(the "123" problem, Toro test 2).

Units: any consistent set; the verification problems use dimensionless
quantities (density, pressure, velocity of order one).

Conventions
-----------
In vacuum regions the state is rho = p = u = 0 and v = 0 (Toro sets the vacuum
state W_0 = (0, 0, 0)); use :func:`riemann_wave_structure` for the speeds of
the vacuum fronts.  A state with rho > 0 and p = 0 (cold gas) is allowed: it is
crossed by a shock or, for diverging flow, it borders a vacuum.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["riemann_solution", "star_state", "riemann_wave_structure"]

_MAX_ITER = 200
_REL_TOL = 1e-15


def _check_state(rho: float, p: float, side: str) -> None:
    if not (np.isfinite(rho) and np.isfinite(p)):
        raise ValueError(f"{side} state must be finite, got rho={rho}, p={p}")
    if rho < 0.0 or p < 0.0:
        raise ValueError(f"{side} state needs rho >= 0 and p >= 0, got rho={rho}, p={p}")
    if rho == 0.0 and p != 0.0:
        raise ValueError(f"{side} state: a vacuum (rho = 0) must have p = 0, got p={p}")


def _sound_speed(rho: float, p: float, gamma: float) -> float:
    """a = sqrt(gamma p / rho) (ideal gas); 0 for vacuum."""
    return math.sqrt(gamma * p / rho) if rho > 0.0 else 0.0


def _f_k(p: float, rho_k: float, p_k: float, a_k: float, gamma: float):
    """Toro's f_K(p) and f_K'(p), eqs. (4.6)/(4.7) and (4.37).

    Shock branch (p > p_K): f = (p - p_K) sqrt(A_K / (p + B_K)),
    A_K = 2 / ((gamma + 1) rho_K), B_K = (gamma - 1) / (gamma + 1) p_K.
    Rarefaction branch (p <= p_K): f = 2 a_K / (gamma - 1) ((p / p_K)^z - 1),
    z = (gamma - 1) / (2 gamma).
    """
    if p > p_k:
        A = 2.0 / ((gamma + 1.0) * rho_k)
        B = (gamma - 1.0) / (gamma + 1.0) * p_k
        q = math.sqrt(A / (p + B))
        f = (p - p_k) * q
        df = q * (1.0 - 0.5 * (p - p_k) / (B + p))
    else:
        z = (gamma - 1.0) / (2.0 * gamma)
        pr = p / p_k
        f = 2.0 * a_k / (gamma - 1.0) * (pr**z - 1.0)
        df = (1.0 / (rho_k * a_k)) * pr ** (-(gamma + 1.0) / (2.0 * gamma)) if p > 0.0 else math.inf
    return f, df


def _initial_guess(rho_l, p_l, u_l, a_l, rho_r, p_r, u_r, a_r, gamma) -> float:
    """Adaptive initial guess for p* (Toro sec. 4.3.2 and 9.5.1, routine GUESSP).

    PVRS (4.47) when the pressure ratio is small and PVRS lies between p_L and
    p_R; otherwise two-rarefaction (4.46) if PVRS < min(p_L, p_R), else
    two-shock (4.48).
    """
    du = u_r - u_l
    p_pv = 0.5 * (p_l + p_r) - 0.125 * du * (rho_l + rho_r) * (a_l + a_r)
    p_pv = max(0.0, p_pv)
    p_min, p_max = min(p_l, p_r), max(p_l, p_r)
    if p_min == 0.0:
        return math.nan  # cold state: no guess; the caller starts from the bracket midpoint
    if p_max / p_min < 2.0 and p_min <= p_pv <= p_max:
        return p_pv
    if p_pv < p_min:
        z = (gamma - 1.0) / (2.0 * gamma)
        num = a_l + a_r - 0.5 * (gamma - 1.0) * du
        den = a_l / p_l**z + a_r / p_r**z
        return max(num / den, 0.0) ** (1.0 / z)
    # two-shock guess around p0 = p_pv >= p_min > 0
    p0 = p_pv
    g_l = math.sqrt((2.0 / ((gamma + 1.0) * rho_l)) / (p0 + (gamma - 1.0) / (gamma + 1.0) * p_l))
    g_r = math.sqrt((2.0 / ((gamma + 1.0) * rho_r)) / (p0 + (gamma - 1.0) / (gamma + 1.0) * p_r))
    return max((g_l * p_l + g_r * p_r - du) / (g_l + g_r), 0.0)


def _solve_star_pressure(rho_l, p_l, u_l, a_l, rho_r, p_r, u_r, a_r, gamma) -> float:
    """Root p* > 0 of f(p) = f_L(p) + f_R(p) + u_R - u_L (Toro eq. 4.5).

    Newton-Raphson (Toro eq. 4.44) started from the adaptive guess, kept inside a
    bracket [lo, hi] of the root and replaced by a bisection step whenever it
    would leave the bracket.  Called only when no vacuum is generated, i.e. when
    f(0) < 0 (Toro eq. 4.82), so a positive root exists.
    """
    du = u_r - u_l

    def func(p):
        fl, dfl = _f_k(p, rho_l, p_l, a_l, gamma)
        fr, dfr = _f_k(p, rho_r, p_r, a_r, gamma)
        return fl + fr + du, dfl + dfr

    lo = 0.0  # f(0) < 0
    hi = max(p_l, p_r, 1e-300)
    while func(hi)[0] < 0.0:
        lo = hi
        hi *= 4.0
        if not np.isfinite(hi):
            raise RuntimeError("could not bracket the star pressure")
    p = _initial_guess(rho_l, p_l, u_l, a_l, rho_r, p_r, u_r, a_r, gamma)
    if not (lo < p < hi):
        p = 0.5 * (lo + hi)
    for _ in range(_MAX_ITER):
        f, df = func(p)
        if f == 0.0:
            return p
        if f < 0.0:
            lo = p
        else:
            hi = p
        p_new = p - f / df if np.isfinite(df) and df > 0.0 else 0.5 * (lo + hi)
        if not (lo < p_new < hi):
            p_new = 0.5 * (lo + hi)
        # Toro's convergence test CHA = |p_new - p_old| / (p_new + p_old) / 2
        if abs(p_new - p) <= _REL_TOL * 0.5 * (p_new + p) or hi - lo <= _REL_TOL * hi:
            return p_new
        p = p_new
    return p


def riemann_wave_structure(rho_l, p_l, v_l, rho_r, p_r, v_r, gamma) -> dict:
    """Wave pattern of the Riemann problem (Toro ch. 4).

    Returns a dict with

    * ``case``: ``"standard"`` (star region present), ``"vacuum_right"``,
      ``"vacuum_left"`` (Toro 4.6.1/4.6.2), ``"vacuum_generation"`` (Toro 4.6.3)
      or ``"vacuum"`` (both states vacuum);
    * ``p_star``, ``u_star``, ``rho_star_l``, ``rho_star_r`` (NaN where there is
      no star state; ``p_star`` = 0 in the vacuum cases);
    * ``left_wave``, ``right_wave``: ``"shock"``, ``"rarefaction"`` or ``None``;
    * ``left_speeds``, ``right_speeds``: ``(S,)`` for a shock, ``(head, tail)``
      for a rarefaction (the tail of a rarefaction into vacuum is the vacuum
      front, Toro eqs. 4.77, 4.80, 4.83); ``()`` when there is no wave;
    * ``a_l``, ``a_r``: the sound speeds of the data.
    """
    gamma = float(gamma)
    if not gamma > 1.0:
        raise ValueError(f"gamma must be > 1, got {gamma}")
    rho_l, p_l, u_l = float(rho_l), float(p_l), float(v_l)
    rho_r, p_r, u_r = float(rho_r), float(p_r), float(v_r)
    _check_state(rho_l, p_l, "left")
    _check_state(rho_r, p_r, "right")
    a_l = _sound_speed(rho_l, p_l, gamma)
    a_r = _sound_speed(rho_r, p_r, gamma)
    g1 = 2.0 / (gamma - 1.0)
    nan = math.nan
    out = dict(p_star=nan, u_star=nan, rho_star_l=nan, rho_star_r=nan,
               left_wave=None, right_wave=None, left_speeds=(), right_speeds=(),
               a_l=a_l, a_r=a_r)

    if rho_l == 0.0 and rho_r == 0.0:
        out.update(case="vacuum", p_star=0.0)
        return out
    if rho_r == 0.0:  # Toro 4.6.1: left rarefaction into vacuum, front S*_L = u_L + 2 a_L/(gamma-1) (4.77)
        out.update(case="vacuum_right", p_star=0.0, left_wave="rarefaction",
                   left_speeds=(u_l - a_l, u_l + g1 * a_l))
        return out
    if rho_l == 0.0:  # Toro 4.6.2: right rarefaction into vacuum, front S*_R = u_R - 2 a_R/(gamma-1) (4.80)
        out.update(case="vacuum_left", p_star=0.0, right_wave="rarefaction",
                   right_speeds=(u_r + a_r, u_r - g1 * a_r))
        return out
    # pressure positivity condition (Toro eq. 4.82): (du)_crit = 2(a_L + a_R)/(gamma-1) > u_R - u_L
    if g1 * (a_l + a_r) <= u_r - u_l:  # Toro 4.6.3: two rarefactions and a vacuum between them (4.83)
        out.update(case="vacuum_generation", p_star=0.0,
                   left_wave="rarefaction", right_wave="rarefaction",
                   left_speeds=(u_l - a_l, u_l + g1 * a_l),
                   right_speeds=(u_r + a_r, u_r - g1 * a_r))
        return out

    p_s = _solve_star_pressure(rho_l, p_l, u_l, a_l, rho_r, p_r, u_r, a_r, gamma)
    f_l, _ = _f_k(p_s, rho_l, p_l, a_l, gamma)
    f_r, _ = _f_k(p_s, rho_r, p_r, a_r, gamma)
    u_s = 0.5 * (u_l + u_r) + 0.5 * (f_r - f_l)  # Toro eq. (4.9)
    out.update(case="standard", p_star=p_s, u_star=u_s)
    g6 = (gamma - 1.0) / (gamma + 1.0)
    z = (gamma - 1.0) / (2.0 * gamma)
    for side, rho_k, p_k, a_k, u_k, sgn in (("l", rho_l, p_l, a_l, u_l, -1.0),
                                           ("r", rho_r, p_r, a_r, u_r, +1.0)):
        key = "left" if side == "l" else "right"
        if p_s > p_k:
            # shock: density (4.50)/(4.57) written as rho_K (p* + g6 p_K)/(g6 p* + p_K), valid for p_K = 0;
            # speed S = u_K -/+ Q_K / rho_K with the mass flux Q_K = sqrt((p* + B_K)/A_K), Toro (4.20), (4.52)
            rho_s = rho_k * (p_s + g6 * p_k) / (g6 * p_s + p_k)
            Q = math.sqrt((p_s + g6 * p_k) * 0.5 * (gamma + 1.0) * rho_k)
            out[f"rho_star_{side}"] = rho_s
            out[f"{key}_wave"] = "shock"
            out[f"{key}_speeds"] = (u_k + sgn * Q / rho_k,)
        else:
            # rarefaction: isentropic star density (4.53)/(4.60), a*_K = a_K (p*/p_K)^z,
            # head u_K -/+ a_K and tail u* -/+ a*_K, (4.55)/(4.62)
            rho_s = rho_k * (p_s / p_k) ** (1.0 / gamma)
            a_s = a_k * (p_s / p_k) ** z
            out[f"rho_star_{side}"] = rho_s
            out[f"{key}_wave"] = "rarefaction"
            out[f"{key}_speeds"] = (u_k + sgn * a_k, u_s + sgn * a_s)
    return out


def star_state(rho_l, p_l, v_l, rho_r, p_r, v_r, gamma):
    """Star-region pressure and velocity ``(p_star, u_star)`` (Toro sec. 4.3).

    p* is the root of Toro eq. (4.5), u* from eq. (4.9).  When a vacuum is
    present or generated (Toro sec. 4.6) there is no star state: the function
    returns ``(0.0, nan)``.
    """
    w = riemann_wave_structure(rho_l, p_l, v_l, rho_r, p_r, v_r, gamma)
    return w["p_star"], w["u_star"]


def _fan(s, rho_k, p_k, u_k, a_k, gamma, sgn):
    """State inside a rarefaction fan at similarity speed s = x/t.

    Left fan (sgn = -1), Toro eq. (4.56); right fan (sgn = +1), eq. (4.63):
    a = 2/(gamma+1) (a_K +/- (gamma-1)/2 (u_K - s)), u = 2/(gamma+1) (-/+ a_K + (gamma-1)/2 u_K + s),
    rho = rho_K (a/a_K)^(2/(gamma-1)), p = p_K (a/a_K)^(2 gamma/(gamma-1)).
    """
    c = 2.0 / (gamma + 1.0)
    a = c * (a_k - sgn * 0.5 * (gamma - 1.0) * (u_k - s))
    a = np.maximum(a, 0.0)
    u = c * (-sgn * a_k + 0.5 * (gamma - 1.0) * u_k + s)
    ratio = a / a_k
    rho = rho_k * ratio ** (2.0 / (gamma - 1.0))
    p = p_k * ratio ** (2.0 * gamma / (gamma - 1.0))
    return rho, p, u


def riemann_solution(x, t, rho_l, p_l, v_l, rho_r, p_r, v_r, gamma, x0=0.0) -> dict:
    """Exact solution of the Riemann problem at positions ``x`` and time ``t``.

    Initial data: (rho_l, p_l, v_l) for x < x0, (rho_r, p_r, v_r) for x > x0;
    ideal gas with ratio of specific heats ``gamma``.  The solution is sampled
    in the similarity variable S = (x - x0)/t following Toro sec. 4.5 (fig. 4.14)
    and sec. 4.6 for vacuum.  At t = 0 the initial data are returned (the right
    state at x = x0).

    Returns a dict of arrays shaped like ``x``: ``rho``, ``p``, ``v`` and the
    specific internal energy ``u`` = p / ((gamma - 1) rho) (0 in vacuum).
    """
    x = np.asarray(x, dtype=float)
    t = float(t)
    if t < 0.0:
        raise ValueError(f"t must be >= 0, got {t}")
    gamma = float(gamma)
    w = riemann_wave_structure(rho_l, p_l, v_l, rho_r, p_r, v_r, gamma)
    rho_l, p_l, u_l = float(rho_l), float(p_l), float(v_l)
    rho_r, p_r, u_r = float(rho_r), float(p_r), float(v_r)
    a_l, a_r = w["a_l"], w["a_r"]

    rho = np.zeros_like(x)
    p = np.zeros_like(x)
    v = np.zeros_like(x)

    if t == 0.0:
        left = x < x0
        rho[...] = np.where(left, rho_l, rho_r)
        p[...] = np.where(left, p_l, p_r)
        v[...] = np.where(left, u_l, u_r)
    else:
        s = (x - x0) / t
        case = w["case"]

        def set_const(mask, r_, p_, u_):
            rho[mask], p[mask], v[mask] = r_, p_, u_

        def set_fan(mask, rho_k, p_k, u_k, a_k, sgn):
            r_, p_, u_ = _fan(s[mask], rho_k, p_k, u_k, a_k, gamma, sgn)
            rho[mask], p[mask], v[mask] = r_, p_, u_

        if case == "standard":
            p_s, u_s = w["p_star"], w["u_star"]
            left_side = s <= u_s
            # left of the contact
            if w["left_wave"] == "shock":
                (S_l,) = w["left_speeds"]
                set_const(left_side & (s <= S_l), rho_l, p_l, u_l)
                set_const(left_side & (s > S_l), w["rho_star_l"], p_s, u_s)
            else:
                head, tail = w["left_speeds"]
                set_const(left_side & (s <= head), rho_l, p_l, u_l)
                set_fan(left_side & (s > head) & (s < tail), rho_l, p_l, u_l, a_l, -1.0)
                set_const(left_side & (s >= tail), w["rho_star_l"], p_s, u_s)
            right_side = ~left_side
            if w["right_wave"] == "shock":
                (S_r,) = w["right_speeds"]
                set_const(right_side & (s >= S_r), rho_r, p_r, u_r)
                set_const(right_side & (s < S_r), w["rho_star_r"], p_s, u_s)
            else:
                head, tail = w["right_speeds"]
                set_const(right_side & (s >= head), rho_r, p_r, u_r)
                set_fan(right_side & (s < head) & (s > tail), rho_r, p_r, u_r, a_r, +1.0)
                set_const(right_side & (s <= tail), w["rho_star_r"], p_s, u_s)
        else:
            # vacuum cases (Toro sec. 4.6); the rest of the domain stays vacuum (zeros)
            if w["left_wave"] == "rarefaction":
                head, front = w["left_speeds"]
                set_const(s <= head, rho_l, p_l, u_l)
                set_fan((s > head) & (s < front), rho_l, p_l, u_l, a_l, -1.0)
            if w["right_wave"] == "rarefaction":
                head, front = w["right_speeds"]
                set_const(s >= head, rho_r, p_r, u_r)
                set_fan((s < head) & (s > front), rho_r, p_r, u_r, a_r, +1.0)

    with np.errstate(divide="ignore", invalid="ignore"):
        u_int = np.where(rho > 0.0, p / ((gamma - 1.0) * np.where(rho > 0.0, rho, 1.0)), 0.0)
    return dict(rho=rho, p=p, v=v, u=u_int)
