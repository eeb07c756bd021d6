"""Two-body impact geometry (taichi_sph.ic.impact_geometry), checked by integrating forward."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from taichi_sph.ic.impact_geometry import (add_spin, impact_initial_conditions,
                                           mutual_escape_speed)
from taichi_sph.ic.lattice import cubic_lattice
from taichi_sph.units import PLANETARY, R_EARTH

G = PLANETARY.G  # Earth masses, Earth radii, hours
CANON = dict(M_t=0.887, M_i=0.133, R_t=1.0, R_i=0.566)  # docs/physics.md sec. 9
D_C = CANON["R_t"] + CANON["R_i"]
V_ESC = math.sqrt(2 * G * (CANON["M_t"] + CANON["M_i"]) / D_C)


def integrate_to_contact(g):
    """Integrate the two bodies (not the relative orbit) forward by t_before from the start."""
    Gm_t, Gm_i = g.G * g.M_t, g.G * g.M_i

    def rhs(_t, y):
        d = y[3:6] - y[0:3]
        a = d / np.linalg.norm(d) ** 3
        return np.concatenate([y[6:9], y[9:12], Gm_i * a, -Gm_t * a])

    y0 = np.concatenate([g.pos_target, g.pos_impactor, g.vel_target, g.vel_impactor])
    sol = solve_ivp(rhs, (0.0, g.t_before), y0, method="DOP853", rtol=1e-11,
                    atol=1e-14 * max(g.d_start, g.v_start, 1.0))
    assert sol.success
    y = sol.y[:, -1]
    return y[0:3], y[3:6], y[6:9], y[9:12]


def orbit_E_L(g, r, v):
    mu_red = g.M_t * g.M_i / (g.M_t + g.M_i)
    eps = 0.5 * v @ v - g.mu / np.linalg.norm(r)
    return eps, mu_red * np.cross(r, v)


CASES = {
    "canonical_parabolic": dict(v_contact_over_vesc=1.0, b=math.sin(math.pi / 4), t_before=1.0),
    "hyperbolic": dict(v_inf=0.6 * V_ESC, angle_deg=30.0, t_before=2.0),
    "hyperbolic_fast_grazing": dict(v_contact=2.0 * V_ESC, angle_deg=80.0, t_before=1.5),
    "near_parabolic_unbound": dict(v_inf=1e-5 * V_ESC, b=0.5, t_before=1.0),
    "near_parabolic_bound": dict(v_contact_over_vesc=1.0 - 1e-9, b=0.5, t_before=1.0),
    "elliptic": dict(v_contact_over_vesc=0.8, b=0.5, t_before=0.4),
    "elliptic_before_apoapsis": dict(v_contact_over_vesc=0.7, angle_deg=20.0, t_before=0.9),
    "head_on_hyperbolic": dict(v_inf=0.3 * V_ESC, b=0.0, t_before=1.0),
    "head_on_elliptic": dict(v_contact_over_vesc=0.85, angle_deg=0.0, t_before=0.3),
    "d_start_hyperbolic": dict(v_inf=0.5 * V_ESC, b=0.6, d_start=8.0),
    "d_start_elliptic": dict(v_contact_over_vesc=0.9, angle_deg=60.0, d_start=4.0),
}


@pytest.mark.parametrize("name", list(CASES))
def test_forward_integration_reaches_contact_as_asked(name):
    kw = CASES[name]
    g = impact_initial_conditions(**CANON, G=G, **kw)
    M = g.M_t + g.M_i
    # COM at rest at the origin
    scale_r, scale_v = g.d_start, max(g.v_start, 1e-3 * g.v_esc)
    assert np.allclose(g.M_t * g.pos_target + g.M_i * g.pos_impactor, 0, atol=1e-14 * M * scale_r)
    assert np.allclose(g.M_t * g.vel_target + g.M_i * g.vel_impactor, 0, atol=1e-14 * M * scale_v)
    # start state: separated, plane x-y, impactor on +x moving along -x, L along +z
    r, v = g.r_rel, g.v_rel
    assert np.linalg.norm(r) > D_C and r[2] == 0 and v[2] == 0
    assert r[0] > 0 and abs(v[1]) <= 1e-12 * np.linalg.norm(v) and v[0] < 0
    if g.b > 0:
        assert g.angular_momentum[2] > 0 and r[1] > 0
    if "d_start" in kw:
        assert g.d_start == pytest.approx(kw["d_start"], rel=1e-12)
        assert np.linalg.norm(r) == pytest.approx(kw["d_start"], rel=1e-12)
    else:
        assert g.t_before == kw["t_before"]
        assert g.d_start == pytest.approx(np.linalg.norm(r), rel=1e-14)

    # energy and angular momentum of the start state match the contact values
    eps0, L0 = orbit_E_L(g, r, v)
    assert eps0 == pytest.approx(g.specific_energy, abs=1e-11 * g.v_esc**2)
    assert np.allclose(L0, g.angular_momentum, rtol=0, atol=1e-11 * g.v_esc * D_C * M)
    assert g.specific_energy == pytest.approx(0.5 * (g.v_contact**2 - g.v_esc**2),
                                              abs=1e-12 * g.v_esc**2)

    # forward integration of the two bodies by t_before
    rt, ri, vt, vi = integrate_to_contact(g)
    rc, vc = ri - rt, vi - vt
    sep, speed = np.linalg.norm(rc), np.linalg.norm(vc)
    assert sep == pytest.approx(D_C, rel=1e-7)
    assert speed == pytest.approx(g.v_contact, rel=1e-7)
    b_num = np.linalg.norm(np.cross(rc, vc)) / (sep * speed)
    assert b_num == pytest.approx(g.b, abs=1e-7)
    assert rc @ vc < 0  # approaching at contact
    assert np.allclose(rc, g.r_rel_contact, atol=1e-7 * D_C)
    assert np.allclose(vc, g.v_rel_contact, atol=1e-7 * g.v_contact)
    eps1, L1 = orbit_E_L(g, rc, vc)
    assert eps1 == pytest.approx(g.specific_energy, abs=1e-8 * g.v_esc**2)
    assert np.allclose(L1, g.angular_momentum, atol=1e-8 * g.v_esc * D_C * M)
    # COM still at rest at the origin
    assert np.allclose(g.M_t * rt + g.M_i * ri, 0, atol=1e-9 * M * D_C)

    # requested speed / angle reported back
    if "v_contact" in kw:
        assert g.v_contact == pytest.approx(kw["v_contact"], rel=1e-14)
    if "v_contact_over_vesc" in kw:
        assert g.v_contact / g.v_esc == pytest.approx(kw["v_contact_over_vesc"], rel=1e-14)
    if "v_inf" in kw:
        assert g.v_inf == pytest.approx(kw["v_inf"], rel=1e-10)
        assert g.v_contact**2 == pytest.approx(kw["v_inf"] ** 2 + g.v_esc**2, rel=1e-14)
    if "angle_deg" in kw:
        assert g.angle_deg == kw["angle_deg"]
        assert g.b == pytest.approx(math.sin(math.radians(kw["angle_deg"])), abs=1e-15)
    else:
        assert g.b == kw["b"]
    assert math.isnan(g.v_inf) == (g.specific_energy < 0)
    # periapsis of the conic: h^2 / (mu (1 + e))
    h = np.linalg.norm(np.cross(r, v))
    assert g.periapsis == pytest.approx(h * h / (g.mu * (1 + g.eccentricity)), rel=1e-9, abs=1e-15)


def test_canonical_case_start_distance():
    """docs/physics.md sec. 9: b = sin 45, v_contact = v_esc, start 1 h before contact."""
    g = impact_initial_conditions(**CANON, b=math.sin(math.radians(45.0)),
                                  v_contact_over_vesc=1.0, t_before=1.0, G=G)
    v_unit_kms = PLANETARY.velocity / 1e3
    print(f"canonical: d_start = {g.d_start:.4f} R_E = {g.d_start * R_EARTH / 1e3:.0f} km "
          f"= {g.d_start / D_C:.3f} (R_t+R_i); v_start = {g.v_start * v_unit_kms:.3f} km/s; "
          f"v_esc = {g.v_esc * v_unit_kms:.3f} km/s; e = {g.eccentricity}; "
          f"q = {g.periapsis:.4f} R_E; L = {g.angular_momentum[2]:.4f} M_E R_E^2/h")
    assert g.specific_energy == 0.0 and g.eccentricity == 1.0 and g.v_inf == 0.0
    # v_esc ~ 9.0 km/s for this pair; start a few radii away, moving slower than at contact
    assert g.v_esc * v_unit_kms == pytest.approx(9.03, abs=0.01)
    assert 4.0 < g.d_start < 5.5
    assert 0.4 * g.v_esc < g.v_start < g.v_esc
    # parabola: independent check with Barker's equation (Murray & Dermott 1999 ch. 2):
    # t - T = sqrt(2 q^3/mu) (D + D^3/3), D = tan(nu/2), r = 2 q / (1 + cos nu)
    mu, q = g.mu, g.periapsis

    def t_from_r(rr):  # time before periapsis on the inbound leg
        nu = math.acos(2 * q / rr - 1)
        D = math.tan(nu / 2)
        return math.sqrt(2 * q**3 / mu) * (D + D**3 / 3)

    assert t_from_r(g.d_start) - t_from_r(D_C) == pytest.approx(1.0, rel=1e-12)


def test_classical_kepler_equations_agree():
    """Time of flight from the hyperbolic and the elliptic Kepler equation (Murray & Dermott
    1999 ch. 2) equals t_before: r = a (1 - e cos E), M = E - e sin E (ellipse);
    r = |a| (e cosh F - 1), M = e sinh F - F (hyperbola)."""
    g = impact_initial_conditions(**CANON, v_inf=0.6 * V_ESC, angle_deg=30.0, d_start=9.0, G=G)
    a, e = abs(g.semi_major_axis), g.eccentricity
    F = lambda rr: math.acosh((rr / a + 1) / e)  # noqa: E731
    Mh = lambda rr: e * math.sinh(F(rr)) - F(rr)  # noqa: E731
    assert math.sqrt(a**3 / g.mu) * (Mh(9.0) - Mh(D_C)) == pytest.approx(g.t_before, rel=1e-11)

    g = impact_initial_conditions(**CANON, v_contact_over_vesc=0.8, b=0.5, d_start=3.0, G=G)
    a, e = g.semi_major_axis, g.eccentricity
    E = lambda rr: math.acos((1 - rr / a) / e)  # noqa: E731
    Me = lambda rr: E(rr) - e * math.sin(E(rr))  # noqa: E731
    assert math.sqrt(a**3 / g.mu) * (Me(3.0) - Me(D_C)) == pytest.approx(g.t_before, rel=1e-11)
    assert g.periapsis == pytest.approx(a * (1 - e), rel=1e-12)


def test_d_start_and_t_before_round_trip():
    g1 = impact_initial_conditions(**CANON, v_inf=0.4 * V_ESC, b=0.7, t_before=1.3, G=G)
    g2 = impact_initial_conditions(**CANON, v_inf=0.4 * V_ESC, b=0.7, d_start=g1.d_start, G=G)
    assert g2.t_before == pytest.approx(1.3, rel=1e-12)
    assert np.allclose(g1.pos_impactor, g2.pos_impactor, rtol=0, atol=1e-11 * g1.d_start)
    assert np.allclose(g1.vel_impactor, g2.vel_impactor, rtol=0, atol=1e-11 * g1.v_start)


def test_elliptic_limits():
    kw = dict(**CANON, v_contact_over_vesc=0.8, b=0.5, G=G)
    g = impact_initial_conditions(**kw, t_before=0.1)
    e = g.eccentricity
    assert g.semi_major_axis == pytest.approx(0.5 * D_C / (1 - 0.8**2), rel=1e-12)
    Q = g.semi_major_axis * (1 + e)
    g_apo = impact_initial_conditions(**kw, d_start=Q)  # start at rest-ish at the apoapsis
    assert abs(g_apo.r_rel @ g_apo.v_rel) < 1e-9 * Q * g_apo.v_start
    g0 = impact_initial_conditions(**{**kw, "b": 0.0}, t_before=0.1)  # head-on from rest
    Q0 = 2 * g0.semi_major_axis
    g0_apo = impact_initial_conditions(**{**kw, "b": 0.0}, d_start=Q0)
    assert g0_apo.r_rel[0] == pytest.approx(Q0, rel=1e-12) and g0_apo.v_start < 1e-9 * g0.v_esc
    # radial Kepler equation r = a (1 - cos E), t = sqrt(a^3/mu) (E - sin E) (e = 1)
    a0 = g0.semi_major_axis
    E_c = math.acos(1 - D_C / a0)
    t_apo = math.sqrt(a0**3 / g0.mu) * (math.pi - (E_c - math.sin(E_c)))
    assert g0_apo.t_before == pytest.approx(t_apo, rel=1e-9)
    with pytest.raises(ValueError, match="d_start must be <= the apoapsis"):
        impact_initial_conditions(**kw, d_start=1.01 * Q)
    period = 2 * math.pi * math.sqrt(g.semi_major_axis**3 / g.mu)
    with pytest.raises(ValueError, match="t_before must be <"):
        impact_initial_conditions(**kw, t_before=period)


def test_mutual_escape_speed():
    v = mutual_escape_speed(CANON["M_t"], CANON["M_i"], CANON["R_t"], CANON["R_i"], G)
    assert v == pytest.approx(V_ESC, rel=1e-15)
    from taichi_sph.units import G_SI, M_EARTH
    v_si = mutual_escape_speed(0.887 * M_EARTH, 0.133 * M_EARTH, R_EARTH, 0.566 * R_EARTH, G_SI)
    assert v * PLANETARY.velocity == pytest.approx(v_si, rel=1e-12)
    with pytest.raises(ValueError, match="R_i must be > 0"):
        mutual_escape_speed(1.0, 1.0, 1.0, 0.0, 1.0)


@pytest.mark.parametrize("kw, match", [
    (dict(b=1.0), r"b must be in \[0, 1\)"),
    (dict(b=-0.1), r"b must be in \[0, 1\)"),
    (dict(b=None, angle_deg=90.0), r"angle_deg must be in \[0, 90\)"),
    (dict(b=0.5, angle_deg=30.0), "exactly one of b, angle_deg"),
    (dict(b=None), "exactly one of b, angle_deg"),
    (dict(M_t=-1.0), "M_t must be > 0"),
    (dict(M_i=-0.1), "M_i must be > 0"),
    (dict(R_t=0.0), "R_t must be > 0"),
    (dict(R_i=-1.0), "R_i must be > 0"),
    (dict(t_before=None, d_start=D_C), "d_start must be > R_t"),
    (dict(t_before=None, d_start=1.0), "d_start must be > R_t"),
    (dict(t_before=1.0, d_start=5.0), "exactly one of t_before, d_start"),
    (dict(t_before=None), "exactly one of t_before, d_start"),
    (dict(t_before=-1.0), "t_before must be > 0"),
    (dict(v_contact_over_vesc=None), "exactly one of v_contact, v_inf, v_contact_over_vesc"),
    (dict(v_inf=1.0), "exactly one of v_contact, v_inf, v_contact_over_vesc"),
    (dict(v_contact_over_vesc=None, v_inf=-1.0), "v_inf must be >= 0"),
    (dict(v_contact_over_vesc=None, v_contact=0.0), "v_contact must be > 0"),
    (dict(G=0.0), "G must be > 0"),
    (dict(b=float("nan")), "b must be finite"),
])
def test_bad_input_raises(kw, match):
    args = dict(**CANON, v_contact_over_vesc=1.0, b=0.5, t_before=1.0, G=G)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        impact_initial_conditions(**args)


def ball(n=16, R=1.0):
    x = cubic_lattice(n, [-R] * 3, [R] * 3)
    return x[np.einsum("ij,ij->i", x, x) <= R * R]


def test_add_spin_angular_momentum_is_I_omega():
    R, M = 2.0, 3.0
    x = ball(16, R) + np.array([5.0, -1.0, 0.5])  # off-origin body
    m = np.full(len(x), M / len(x))
    v0 = np.tile([0.3, -0.2, 0.1], (len(x), 1))  # bulk motion, unchanged by the spin
    P = 5.0
    v = add_spin(x, v0, period=P)
    c = x.mean(axis=0)
    d = x - c
    L = (m[:, None] * np.cross(d, v - v0)).sum(axis=0)
    I = (m * (d[:, 0] ** 2 + d[:, 1] ** 2)).sum()
    w = 2 * math.pi / P
    assert L[2] == pytest.approx(I * w, rel=1e-12)
    assert np.allclose(L[:2], 0, atol=1e-12 * I * w)
    assert I == pytest.approx(0.4 * M * R * R, rel=0.03)  # uniform sphere, 2/5 M R^2
    assert np.allclose((m[:, None] * (v - v0)).sum(axis=0), 0, atol=1e-12 * M * w * R)
    assert np.array_equal(v0, np.tile([0.3, -0.2, 0.1], (len(x), 1)))  # input untouched

    # tilted axis, omega option, retrograde: L = I_tensor . Omega
    axis = np.array([1.0, 2.0, 2.0])
    Omega = -0.7 * axis / 3.0
    v = add_spin(x, np.zeros_like(x), omega=-0.7, axis=axis, mass=m)
    L = (m[:, None] * np.cross(d, v)).sum(axis=0)
    I_t = (m[:, None, None] * (np.einsum("ij,ij->i", d, d)[:, None, None] * np.eye(3)
                              - d[:, :, None] * d[:, None, :])).sum(axis=0)
    assert np.allclose(L, I_t @ Omega, rtol=1e-12, atol=1e-14)

    # explicit centre
    v = add_spin(x, np.zeros_like(x), omega=1.0, centre=[0.0, 0.0, 0.0])
    assert np.allclose(v, np.cross([0.0, 0.0, 1.0], x))


def test_add_spin_bad_input():
    x = ball(4)
    with pytest.raises(ValueError, match="exactly one of period, omega"):
        add_spin(x, np.zeros_like(x))
    with pytest.raises(ValueError, match="exactly one of period, omega"):
        add_spin(x, np.zeros_like(x), period=1.0, omega=1.0)
    with pytest.raises(ValueError, match="period must be > 0"):
        add_spin(x, np.zeros_like(x), period=-1.0)
    with pytest.raises(ValueError, match="axis must be"):
        add_spin(x, np.zeros_like(x), omega=1.0, axis=(0, 0, 0))
    with pytest.raises(ValueError, match="vel must have the shape"):
        add_spin(x, np.zeros((1, 3)), omega=1.0)


def test_L_total_fixes_the_angular_momentum_about_the_centre_of_mass():
    """impact_particles(L_total=...): the particles' total angular momentum about their centre of
    mass is the requested value to 1e-6, also for spinning bodies (their own share is counted)."""
    from taichi_sph.recipes.impact import impact_particles
    from taichi_sph.recipes.planet import Body
    from taichi_sph.units import PLANETARY

    rng = np.random.default_rng(4)

    def ball(n, mass, radius, spin):
        u = rng.normal(size=(n, 3))
        x = radius * u / np.linalg.norm(u, axis=1)[:, None] * rng.uniform(0, 1, n)[:, None] ** (1 / 3)
        v = spin * np.cross([0.3, 0.0, 1.0], x)  # a tilted rotation: S has x and z parts
        return Body(x=x, v=v, m=np.full(n, mass / n), h=np.full(n, 0.1), u=np.full(n, 1.0),
                    mat=np.full(n, 101, np.int32), meta={})

    for spin in (0.0, 0.05):
        target, impactor = ball(500, 1.0, 1.0, spin), ball(100, 0.14, 0.55, -spin)
        for L_req in (0.3, 0.6, 0.9):  # internal units (M_E R_E^2 / h); the grazing limit is ~1.04 here
            arrays, geo = impact_particles(target, impactor, v_contact_over_vesc=1.0, L_total=L_req, t_before=1.0,
                                           units=PLANETARY)
            m, x, v = arrays["m"], arrays["x"], arrays["v"]
            com_x = (m[:, None] * x).sum(0) / m.sum()
            com_v = (m[:, None] * v).sum(0) / m.sum()
            L = np.linalg.norm((m[:, None] * np.cross(x - com_x, v - com_v)).sum(0))
            assert L == pytest.approx(L_req, rel=1e-6), (spin, L_req, L)
            assert 0.0 < geo.b < 1.0
    with pytest.raises(ValueError, match="L_orbit"):
        impact_particles(ball(50, 1.0, 1.0, 0.0), ball(20, 0.1, 0.5, 0.0), v_contact_over_vesc=1.0, L_total=50.0,
                         t_before=1.0, units=PLANETARY)


def test_b_and_L_total_are_exclusive(capsys):
    """Refused when the parameters are resolved, before a body is settled or a kernel compiled (exit 2)."""
    from taichi_sph import cli
    from taichi_sph.params import ParameterError
    from taichi_sph.scene import load_scene

    for scene in ("benz1986", "canonical"):
        with pytest.raises(ParameterError, match="b and L_total"):
            load_scene(scene).resolve({"b": "0.5", "L_total": "1.2", "n": "200"})
        assert load_scene(scene).resolve({"L_total": "1.2"})["b"] is None
    rc = cli.main(["run", "benz1986", "--set", "b=0.5", "--set", "L_total=1.2", "--out", "/nonexistent/never"])
    err = capsys.readouterr().err
    assert rc == cli.EXIT_BAD_INPUT and "b and L_total" in err and len(err.strip().splitlines()) == 1
