"""Tests of the exact solutions in taichi_sph.analysis.exact (pure numpy/scipy; no Taichi needed).

Reference values: docs/physics.md sec. 8 (Sod table, Sedov xi0, Noh, Gresho) and
Toro (2009), Table 4.3 (exact star states of his tests 1-5).
"""
import math

import numpy as np
import pytest

from taichi_sph.analysis.exact import (
    gresho_solution,
    noh_shock_radius,
    noh_solution,
    riemann_solution,
    riemann_wave_structure,
    sedov_profile,
    sedov_shock_radius,
    sedov_xi0,
    star_state,
)
from taichi_sph.analysis.exact import sedov as sedov_mod


# ---------------------------------------------------------------------------
# Riemann problem
# ---------------------------------------------------------------------------

SOD = (1.0, 1.0, 0.0, 0.125, 0.1, 0.0)  # rho_l, p_l, v_l, rho_r, p_r, v_r

# docs/physics.md sec. 8: p*, u*, rho*_L, rho*_R, shock speed, rarefaction head, tail
SOD_TABLE = {
    1.4: (0.30313, 0.92745, 0.42632, 0.26557, 1.75216, -1.18322, -0.07027),
    5.0 / 3.0: (0.29395, 0.84119, 0.47969, 0.22981, 1.84447, -1.29099, -0.16940),
}


@pytest.mark.parametrize("gamma", sorted(SOD_TABLE))
def test_sod_star_state_and_wave_speeds(gamma):
    ref = SOD_TABLE[gamma]
    w = riemann_wave_structure(*SOD, gamma)
    assert w["case"] == "standard"
    assert w["left_wave"] == "rarefaction" and w["right_wave"] == "shock"
    got = (w["p_star"], w["u_star"], w["rho_star_l"], w["rho_star_r"],
           w["right_speeds"][0], w["left_speeds"][0], w["left_speeds"][1])
    np.testing.assert_allclose(got, ref, rtol=1e-4)
    p_s, u_s = star_state(*SOD, gamma)
    assert p_s == w["p_star"] and u_s == w["u_star"]


# Toro (2009) Table 4.3, gamma = 1.4: data (rho_l, u_l, p_l, rho_r, u_r, p_r) and exact p*, u*, rho*_L, rho*_R
TORO_TESTS = [
    ((1.0, 0.0, 1.0, 0.125, 0.0, 0.1), (0.30313, 0.92745, 0.42632, 0.26557)),
    ((1.0, -2.0, 0.4, 1.0, 2.0, 0.4), (0.00189, 0.0, 0.02185, 0.02185)),            # "123" problem
    ((1.0, 0.0, 1000.0, 1.0, 0.0, 0.01), (460.894, 19.5975, 0.57506, 5.99924)),      # p ratio 1e5
    ((1.0, 0.0, 0.01, 1.0, 0.0, 100.0), (46.0950, -6.19633, 5.99242, 0.57511)),
    ((5.99924, 19.5975, 460.894, 5.99242, -6.19633, 46.0950), (1691.64, 8.68975, 14.2823, 31.0426)),
]


@pytest.mark.parametrize("data,ref", TORO_TESTS)
def test_toro_table_4_3(data, ref):
    rl, ul, pl, rr, ur, pr = data
    w = riemann_wave_structure(rl, pl, ul, rr, pr, ur, 1.4)
    got = np.array([w["p_star"], w["u_star"], w["rho_star_l"], w["rho_star_r"]])
    ref = np.array(ref)
    # the table gives 6 significant figures (3 for the 123 problem's p*): compare to its last digit
    digits = np.array([5, 5, 5, 5])
    tol = np.maximum(np.abs(ref) * 1e-5, 0.6 * 10.0 ** (-digits))
    assert np.all(np.abs(got - ref) <= tol), (got, ref)


def test_star_pressure_is_root_of_pressure_function():
    """p* from the Newton iteration satisfies f(p*) = 0 (Toro eq. 4.5) to rounding."""
    from taichi_sph.analysis.exact.riemann import _f_k, _sound_speed

    for data, _ in TORO_TESTS:
        rl, ul, pl, rr, ur, pr = data
        g = 1.4
        p_s, _ = star_state(rl, pl, ul, rr, pr, ur, g)
        fl, _ = _f_k(p_s, rl, pl, _sound_speed(rl, pl, g), g)
        fr, _ = _f_k(p_s, rr, pr, _sound_speed(rr, pr, g), g)
        assert abs(fl + fr + ur - ul) < 1e-12 * max(1.0, abs(ul) + abs(ur) + abs(fl) + abs(fr))


def _conserved(s, gamma):
    rho, v, p = s["rho"], s["v"], s["p"]
    return np.array([rho, rho * v, 0.5 * rho * v**2 + p / (gamma - 1.0)])


def _flux(rho, p, v, gamma):
    e = 0.5 * rho * v**2 + p / (gamma - 1.0)
    return np.array([rho * v, rho * v**2 + p, v * (e + p)])


CONSERVATION_CASES = [
    (SOD, 1.4),
    (SOD, 5.0 / 3.0),
    ((1.0, 0.4, -2.0, 1.0, 0.4, 2.0), 1.4),              # Toro test 2 (123)
    ((1.0, 1000.0, 0.0, 1.0, 0.01, 0.0), 1.4),           # Toro test 3, strong shock
    ((1.0, 0.01, 0.0, 1.0, 100.0, 0.0), 1.4),            # Toro test 4
    ((5.99924, 460.894, 19.5975, 5.99242, 46.0950, -6.19633), 1.4),  # Toro test 5, two shocks
    ((1.0, 0.4, -4.0, 1.0, 0.4, 4.0), 1.4),              # vacuum generation (Toro 4.6.3)
    ((1.0, 1.0, 0.5, 0.0, 0.0, 0.0), 5.0 / 3.0),         # right vacuum (Toro 4.6.1)
    ((0.0, 0.0, 0.0, 2.0, 3.0, -0.5), 1.4),              # left vacuum (Toro 4.6.2)
    ((1.0, 0.0, 1.0, 1.0, 0.0, -1.0), 5.0 / 3.0),        # cold collision (1D Noh)
]


@pytest.mark.parametrize("data,gamma", CONSERVATION_CASES)
def test_riemann_solution_conserves_mass_momentum_energy(data, gamma):
    """int U(x,t) dx - int U(x,0) dx = t (F(W_L) - F(W_R)) exactly, on a domain the waves do not leave.

    Integrated piecewise between the wave positions (Gauss-Legendre, exact on the
    constant states and converged on the smooth fans); this checks the star
    states, the shock speeds (Rankine-Hugoniot) and the fans together.
    """
    rl, pl, vl, rr, pr, vr = data
    t, x0 = 0.1, 0.3
    w = riemann_wave_structure(*data, gamma)
    speeds = list(w["left_speeds"]) + list(w["right_speeds"])
    if w["case"] == "standard":
        speeds.append(w["u_star"])
    speeds = np.array(speeds)
    a, b = x0 + 1.5 * t * speeds.min() - 1.0, x0 + 1.5 * t * speeds.max() + 1.0
    breaks = np.unique(np.concatenate([[a, b], x0 + t * speeds]))
    xg, wg = np.polynomial.legendre.leggauss(40)
    total = np.zeros(3)
    for lo, hi in zip(breaks[:-1], breaks[1:]):
        x = 0.5 * (hi - lo) * xg + 0.5 * (hi + lo)
        total += 0.5 * (hi - lo) * _conserved(riemann_solution(x, t, *data, gamma, x0=x0), gamma) @ wg
    initial = (x0 - a) * _conserved(dict(rho=rl, v=vl, p=pl), gamma) + (b - x0) * _conserved(
        dict(rho=rr, v=vr, p=pr), gamma)
    expected = initial + t * (_flux(rl, pl, vl, gamma) - _flux(rr, pr, vr, gamma))
    scale = np.abs(initial) + t * np.abs(_flux(rl, pl, vl, gamma)) + t * np.abs(_flux(rr, pr, vr, gamma)) + 1e-300
    np.testing.assert_array_less(np.abs(total - expected) / scale, 1e-10)


def test_rarefaction_fan_invariants_and_continuity():
    """Inside the left fan of Sod: p/rho^gamma and u + 2a/(gamma-1) are those of the left state (Toro 4.4.2)."""
    g = 1.4
    w = riemann_wave_structure(*SOD, g)
    head, tail = w["left_speeds"]
    t = 0.25
    x = t * np.linspace(head, tail, 101)[1:-1]
    s = riemann_solution(x, t, *SOD, g)
    a = np.sqrt(g * s["p"] / s["rho"])
    np.testing.assert_allclose(s["p"] / s["rho"] ** g, 1.0, rtol=1e-12)
    np.testing.assert_allclose(s["v"] + 2.0 * a / (g - 1.0), 2.0 * math.sqrt(g) / (g - 1.0), rtol=1e-12)
    assert np.all(np.diff(s["rho"]) < 0.0)
    eps = 1e-9
    edges = riemann_solution(t * np.array([head - eps, head + eps, tail - eps, tail + eps]), t, *SOD, g)
    np.testing.assert_allclose(edges["rho"][[0, 2]], edges["rho"][[1, 3]], rtol=1e-7)
    np.testing.assert_allclose(edges["rho"][3], w["rho_star_l"], rtol=1e-7)
    # internal energy output
    np.testing.assert_allclose(s["u"], s["p"] / ((g - 1.0) * s["rho"]), rtol=1e-14)


def test_sod_sampled_regions_and_shape():
    g = 1.4
    t = 0.2
    x = np.array([[-0.5, -0.01], [0.1, 0.25], [0.3, 0.5]])
    s = riemann_solution(x, t, *SOD, g)
    assert s["rho"].shape == x.shape and s["u"].shape == x.shape
    w = riemann_wave_structure(*SOD, g)
    assert s["rho"][0, 0] == 1.0 and s["p"][0, 0] == 1.0 and s["v"][0, 0] == 0.0
    # x = 0.1: between the tail (-0.014) and the contact (0.185): left star state
    np.testing.assert_allclose([s["rho"][1, 0], s["p"][1, 0], s["v"][1, 0]],
                               [w["rho_star_l"], w["p_star"], w["u_star"]], rtol=1e-14)
    # x = 0.25: between the contact and the shock (0.350): right star state
    np.testing.assert_allclose([s["rho"][1, 1], s["p"][1, 1], s["v"][1, 1]],
                               [w["rho_star_r"], w["p_star"], w["u_star"]], rtol=1e-14)
    assert s["rho"][2, 1] == 0.125 and s["p"][2, 1] == 0.1
    # t = 0: the initial data
    s0 = riemann_solution(np.array([-0.1, 0.1]), 0.0, *SOD, g)
    np.testing.assert_array_equal(s0["rho"], [1.0, 0.125])


def test_123_problem_near_vacuum_is_symmetric():
    g = 1.4
    data = (1.0, 0.4, -2.0, 1.0, 0.4, 2.0)
    x = np.linspace(-0.5, 0.5, 201)
    s = riemann_solution(x, 0.15, *data, g)
    np.testing.assert_allclose(s["rho"], s["rho"][::-1], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(s["v"], -s["v"][::-1], rtol=1e-12, atol=1e-14)
    assert s["rho"].min() == pytest.approx(0.02185, abs=1e-5)
    assert np.all(s["p"] > 0.0)


def test_vacuum_generation():
    """Toro sec. 4.6.3: for u_R - u_L >= 2(a_L + a_R)/(gamma-1) a vacuum opens between the two fans."""
    g = 1.4
    data = (1.0, 0.4, -4.0, 1.0, 0.4, 4.0)
    a = math.sqrt(g * 0.4)
    w = riemann_wave_structure(*data, g)
    assert w["case"] == "vacuum_generation"
    assert w["left_speeds"][1] == pytest.approx(-4.0 + 2.0 * a / (g - 1.0), rel=1e-14)
    assert w["right_speeds"][1] == pytest.approx(4.0 - 2.0 * a / (g - 1.0), rel=1e-14)
    p_s, u_s = star_state(*data, g)
    assert p_s == 0.0 and math.isnan(u_s)
    t = 0.1
    x = t * np.array([-4.5, -0.2, 0.0, 0.2, 4.5])
    s = riemann_solution(x, t, *data, g)
    np.testing.assert_array_equal(s["rho"][1:4], 0.0)
    np.testing.assert_array_equal(s["p"][1:4], 0.0)
    assert np.all(s["rho"][[0, 4]] > 0.0)
    # density goes continuously to 0 at the vacuum fronts
    edge = riemann_solution(t * np.array([w["left_speeds"][1] - 1e-8]), t, *data, g)
    assert edge["rho"][0] < 1e-6
    # just below the critical velocity difference there is a star state with tiny p*
    du_crit = 4.0 * a / (g - 1.0)
    p_s, u_s = star_state(1.0, 0.4, -0.49 * du_crit, 1.0, 0.4, 0.49 * du_crit, g)
    assert 0.0 < p_s < 1e-9 and abs(u_s) < 1e-12


def test_invalid_input():
    with pytest.raises(ValueError):
        riemann_solution(np.zeros(3), 0.1, 1.0, -1.0, 0.0, 1.0, 1.0, 0.0, 1.4)
    with pytest.raises(ValueError):
        star_state(1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0)


# ---------------------------------------------------------------------------
# Sedov-Taylor
# ---------------------------------------------------------------------------

# docs/physics.md sec. 8
XI0_TABLE = {(3, 5.0 / 3.0): 1.15167, (3, 1.4): 1.03278,
             (2, 5.0 / 3.0): 1.15379, (2, 1.4): 1.00402,
             (1, 5.0 / 3.0): 1.18373, (1, 1.4): 0.97545}


@pytest.mark.parametrize("dim,gamma", sorted(XI0_TABLE))
def test_sedov_xi0_table(dim, gamma):
    assert sedov_xi0(gamma, dim) == pytest.approx(XI0_TABLE[(dim, gamma)], rel=1e-4)


@pytest.mark.parametrize("dim,gamma", sorted(XI0_TABLE))
def test_sedov_closed_form_matches_similarity_odes(dim, gamma):
    """Kamm-Timmes closed form vs direct integration of the similarity ODEs (independent derivation)."""
    sol, eps_ode, mass_ode = sedov_mod._ode_solution(gamma, dim)
    eps_kt = sedov_mod._energy_integral(gamma, dim)
    assert eps_kt == pytest.approx(eps_ode, rel=1e-6)
    lam = np.linspace(0.05, 1.0, 40)
    y = sol(np.log(lam))
    # ODE normalisation at E = rho0 = t = 1: rho = G, v = Rdot U, p = Rdot^2 P
    R = float(sedov_shock_radius(1.0, 1.0, 1.0, gamma, dim))
    Rdot = 2.0 * R / (dim + 2.0)
    prof = sedov_profile(lam * R, 1.0, 1.0, 1.0, gamma, dim)
    rho2 = (gamma + 1.0) / (gamma - 1.0)
    np.testing.assert_allclose(prof["rho"], np.exp(y[0]), rtol=1e-6, atol=1e-9 * rho2)
    np.testing.assert_allclose(prof["v"], Rdot * y[1], rtol=1e-6)
    np.testing.assert_allclose(prof["p"], Rdot**2 * np.exp(y[2]), rtol=1e-6)


def _sigma(dim):
    return {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}[dim]


def _sedov_mass_energy(t, E, rho0, gamma, dim, r_in=0.0, n=400):
    R = float(sedov_shock_radius(t, E, rho0, gamma, dim))
    xg, wg = np.polynomial.legendre.leggauss(n)
    r = r_in + (R - r_in) * 0.5 * (xg + 1.0)
    wr = 0.5 * (R - r_in) * wg * _sigma(dim) * r ** (dim - 1)
    s = sedov_profile(r, t, E, rho0, gamma, dim)
    mass = np.sum(wr * s["rho"])
    energy = np.sum(wr * (0.5 * s["rho"] * s["v"] ** 2 + s["p"] / (gamma - 1.0)))
    return R, mass, energy


@pytest.mark.parametrize("dim,gamma", sorted(XI0_TABLE))
def test_sedov_profile_mass_energy_and_shock_state(dim, gamma):
    t, E, rho0 = 0.3, 2.5, 0.7
    R, mass, energy = _sedov_mass_energy(t, E, rho0, gamma, dim)
    assert R == pytest.approx(sedov_xi0(gamma, dim) * (E * t**2 / rho0) ** (1.0 / (dim + 2)), rel=1e-14)
    swept = rho0 * _sigma(dim) * R**dim / dim
    assert mass == pytest.approx(swept, rel=1e-6)
    assert energy == pytest.approx(E, rel=1e-6)
    # strong-shock state just inside R (docs/physics.md sec. 8), ambient just outside
    Rdot = 2.0 * R / ((dim + 2.0) * t)
    s = sedov_profile(np.array([R * (1.0 - 1e-10), R * (1.0 + 1e-10)]), t, E, rho0, gamma, dim)
    assert s["rho"][0] == pytest.approx((gamma + 1.0) / (gamma - 1.0) * rho0, rel=1e-7)
    assert s["v"][0] == pytest.approx(2.0 * Rdot / (gamma + 1.0), rel=1e-7)
    assert s["p"][0] == pytest.approx(2.0 * rho0 * Rdot**2 / (gamma + 1.0), rel=1e-7)
    assert (s["rho"][1], s["p"][1], s["v"][1]) == (rho0, 0.0, 0.0)
    # centre: no mass, no velocity, finite pressure; density increasing outwards
    r = np.linspace(0.0, R, 200)
    c = sedov_profile(r, t, E, rho0, gamma, dim)
    assert c["rho"][0] == 0.0 and c["v"][0] == 0.0 and c["p"][0] > 0.0
    assert np.all(np.diff(c["rho"]) >= 0.0) and np.all(np.diff(c["v"]) > 0.0)


@pytest.mark.parametrize("dim,gamma", [(1, 2.0), (2, 2.0), (3, 2.0), (3, 7.0), (3, 10.0), (1, 3.0), (2, 5.0)])
def test_sedov_other_gammas(dim, gamma):
    """gamma = 2 (ODE branch), j = 3 gamma = 7 (singular power law), gamma > 7 (central vacuum)."""
    K = sedov_mod._kt_constants(gamma, dim)
    lam_v = K["lam_min"] if K is not None else 0.0
    t, E, rho0 = 1.0, 1.0, 1.0
    R, mass, energy = _sedov_mass_energy(t, E, rho0, gamma, dim, r_in=lam_v * float(
        sedov_shock_radius(t, E, rho0, gamma, dim)), n=600)
    tol = 1e-4 if lam_v > 0.0 else 1e-6  # the vacuum edge has an integrable (lambda - lambda_v)^(2/(gamma-2)) zero
    assert mass == pytest.approx(rho0 * _sigma(dim) * R**dim / dim, rel=tol)
    assert energy == pytest.approx(E, rel=tol)
    # xi0 is continuous in gamma across the special values
    lo, hi = sedov_xi0(gamma - 1e-3, dim), sedov_xi0(gamma + 1e-3, dim)
    assert min(lo, hi) < sedov_xi0(gamma, dim) < max(lo, hi)
    assert abs(hi - lo) < 1e-2
    if lam_v > 0.0:
        s = sedov_profile(np.array([0.0, 0.5 * lam_v * R]), t, E, rho0, gamma, dim)
        np.testing.assert_array_equal(s["rho"], 0.0)


# ---------------------------------------------------------------------------
# Noh
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("dim,rho_post", [(1, 4.0), (2, 16.0), (3, 64.0)])
def test_noh_post_shock_density_and_shock_speed(dim, rho_post):
    t = 0.6
    r_s = float(noh_shock_radius(t))
    assert r_s == pytest.approx(t / 3.0, rel=1e-15)
    r = np.array([0.0, 0.5 * r_s, 0.999 * r_s, 1.001 * r_s, 0.5, 1.0])
    s = noh_solution(r, t, gamma=5.0 / 3.0, dim=dim)
    np.testing.assert_allclose(s["rho"][:3], rho_post, rtol=1e-14)
    np.testing.assert_array_equal(s["v"][:3], 0.0)
    np.testing.assert_allclose(s["u"][:3], 0.5, rtol=1e-14)  # u2 = v0^2/2
    np.testing.assert_allclose(s["rho"][3:], (1.0 + t / r[3:]) ** (dim - 1), rtol=1e-14)
    np.testing.assert_array_equal(s["v"][3:], -1.0)
    np.testing.assert_array_equal(s["p"][3:], 0.0)


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("gamma", [1.4, 5.0 / 3.0])
def test_noh_jump_conditions_and_mass(dim, gamma):
    """Rankine-Hugoniot in the shock frame, and mass conservation against the inflow."""
    t, v0, rho0 = 0.8, 1.3, 0.9
    D = float(noh_shock_radius(t, gamma, v0)) / t
    eps = 1e-9
    rs = D * t
    s = noh_solution(np.array([rs * (1 - eps), rs * (1 + eps)]), t, gamma, dim, rho0, v0)
    (r2, r1), (p2, p1), (v2, v1) = s["rho"], s["p"], s["v"]
    m = r1 * (v1 - D)
    assert r2 * (v2 - D) == pytest.approx(m, rel=1e-7)
    assert r2 * (v2 - D) ** 2 + p2 == pytest.approx(r1 * (v1 - D) ** 2 + p1, rel=1e-7)
    e1 = 0.5 * (v1 - D) ** 2 + s["u"][1] + p1 / r1
    e2 = 0.5 * (v2 - D) ** 2 + s["u"][0] + p2 / r2
    assert e2 == pytest.approx(e1, rel=1e-7)
    # mass within r_b at t equals the initial mass within r_b + v0 t
    r_b = 1.0
    xg, wg = np.polynomial.legendre.leggauss(200)
    r = rs + (r_b - rs) * 0.5 * (xg + 1.0)
    w = 0.5 * (r_b - rs) * wg * _sigma(dim) * r ** (dim - 1)
    mass = np.sum(w * noh_solution(r, t, gamma, dim, rho0, v0)["rho"])
    mass += rho0 * ((gamma + 1.0) / (gamma - 1.0)) ** dim * _sigma(dim) * rs**dim / dim
    assert mass == pytest.approx(rho0 * _sigma(dim) * (r_b + v0 * t) ** dim / dim, rel=1e-10)


@pytest.mark.parametrize("gamma", [1.4, 5.0 / 3.0])
def test_noh_planar_matches_riemann_cold_collision(gamma):
    """1D Noh = Riemann problem of two cold streams (rho0, v0) and (rho0, -v0), by symmetry."""
    t = 0.5
    x = np.linspace(-1.0, 1.0, 41)
    rs = riemann_solution(x, t, 1.0, 0.0, 1.0, 1.0, 0.0, -1.0, gamma)
    ns = noh_solution(x, t, gamma, dim=1)
    keep = np.abs(np.abs(x) - float(noh_shock_radius(t, gamma))) > 1e-9
    np.testing.assert_allclose(rs["rho"][keep], ns["rho"][keep], rtol=1e-10)
    np.testing.assert_allclose(rs["p"][keep], ns["p"][keep], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(np.abs(rs["v"][keep]), np.abs(ns["v"][keep]), rtol=1e-10, atol=1e-14)


def test_noh_initial_state():
    s = noh_solution(np.array([0.0, 0.5]), 0.0, dim=3)
    np.testing.assert_array_equal(s["rho"], 1.0)
    np.testing.assert_array_equal(s["v"], [0.0, -1.0])
    np.testing.assert_array_equal(s["p"], 0.0)


# ---------------------------------------------------------------------------
# Gresho
# ---------------------------------------------------------------------------

def test_gresho_values_and_continuity():
    s = gresho_solution(np.array([0.0, 0.1, 0.3, 0.5]))
    np.testing.assert_allclose(s["v_phi"], [0.0, 0.5, 0.5, 0.0], rtol=1e-15, atol=0)
    np.testing.assert_allclose(s["p"], [5.0, 5.125, 9.0 + 1.125 - 6.0 + 4.0 * math.log(1.5), 3.0 + 4.0 * math.log(2.0)],
                               rtol=1e-14)
    np.testing.assert_array_equal(s["rho"], 1.0)
    for r0 in (0.2, 0.4):
        e = gresho_solution(np.array([r0 - 1e-12, r0, r0 + 1e-12]))
        assert np.ptp(e["v_phi"]) < 1e-10
        assert np.ptp(e["p"]) < 1e-10
    assert gresho_solution(np.array([0.2]))["v_phi"][0] == pytest.approx(1.0)
    assert gresho_solution(np.array([0.2]))["p"][0] == pytest.approx(5.5)


def test_gresho_is_in_radial_equilibrium():
    """dP/dr = rho v_phi^2 / r (centrifugal balance), checked by central differences."""
    r = np.concatenate([np.linspace(0.01, 0.19, 19), np.linspace(0.21, 0.39, 19), np.linspace(0.41, 0.8, 10)])
    h = 1e-6
    dp = (gresho_solution(r + h)["p"] - gresho_solution(r - h)["p"]) / (2 * h)
    s = gresho_solution(r)
    np.testing.assert_allclose(dp, s["rho"] * s["v_phi"] ** 2 / r, rtol=1e-6, atol=1e-8)


def test_scalar_inputs_give_0d_arrays():
    for s in (riemann_solution(0.1, 0.2, *SOD, 1.4), riemann_solution(0.1, 0.0, *SOD, 1.4),
              sedov_profile(0.3, 1.0, 1.0, 1.0, 1.4, 3), noh_solution(0.1, 0.6), gresho_solution(0.3)):
        for value in s.values():
            assert np.ndim(value) == 0 and np.isfinite(value)
