"""Hydrostatic two-layer planet profiles and shell particle placement (taichi_sph.ic)."""
import time

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid, simpson

from taichi_sph import backend
from taichi_sph.eos import evaluate, material
from taichi_sph.ic.planet_profile import PlanetProfile, hydrostatic_profile, place_particles
from taichi_sph.units import G_SI, M_EARTH, R_EARTH


#: f64 round-off, or f32's ~1e-7 (the EOS kernel runs in the backend's precision).
TIGHT = 1e-9 if backend.current().precision == "f64" else 5e-6


def total_mass_simpson(p):
    return sum(simpson(4 * np.pi * p.r[sl] ** 2 * p.rho[sl], x=p.r[sl])
               for _, sl in p.layer_slices())


@pytest.fixture(scope="module")
def earth():
    evaluate("iron", [7800.0], [0.0])  # compile the host EOS kernel outside the timing
    t0 = time.perf_counter()
    p = hydrostatic_profile(M_EARTH, 0.3, "iron", "granite", temperature_K=2000.0)
    p.elapsed_s = time.perf_counter() - t0
    return p


def test_earth_bulk_numbers(earth):
    s = earth.summary()
    print("Earth profile:", {k: (round(v, 4) if isinstance(v, float) else v) for k, v in s.items()},
          f"built in {earth.elapsed_s:.2f} s")
    assert earth.elapsed_s < 2.0
    assert 0.95 < earth.radius / R_EARTH < 1.05
    # Tillotson iron (Melosh) at 2000 K is softer than real iron at > 100 GPa (13,000
    # kg/m^3 at ~230 GPa instead of ~360 GPa), and the granite mantle is lighter than
    # Earth's, so the centre (~450 GPa) is denser than PREM's 13,000 kg/m^3.
    assert 1.0e4 < earth.central_density < 1.7e4
    assert earth.rho[-1] < material("granite").rho0  # thermally expanded surface
    assert 0.4 < earth.core_radius / earth.radius < 0.6


def test_earth_mass_and_core_fraction(earth):
    p = earth
    assert p.m_enclosed[-1] == pytest.approx(M_EARTH, rel=1e-12)
    assert p.m_enclosed[0] == 0.0 and p.r[0] == 0.0
    # Mass conservation, independently: integral of 4 pi r^2 rho dr over the output
    # (Simpson per layer for the total; trapezoid, O(dr^2), for the running mass).
    assert total_mass_simpson(p) == pytest.approx(M_EARTH, rel=1e-6)
    m_int = cumulative_trapezoid(4 * np.pi * p.r**2 * p.rho, p.r, initial=0.0)
    np.testing.assert_allclose(m_int, p.m_enclosed, atol=1e-5 * M_EARTH)
    core = p.material == material("iron").mat_id
    assert p.m_enclosed[core].max() == pytest.approx(0.3 * M_EARTH, rel=1e-12)
    assert p.r[core].max() == pytest.approx(p.core_radius)
    assert np.all(p.r[~core] >= p.core_radius)
    # Density jumps up into the core; pressure is continuous at the boundary.
    i = np.nonzero(core)[0][-1]
    assert p.r[i] == p.r[i + 1] and p.P[i] == p.P[i + 1] and p.rho[i] > 1.5 * p.rho[i + 1]


def test_earth_hydrostatic_balance(earth):
    p = earth
    # Integral form: P(r) = integral_r^R G m rho / r'^2 dr'  (P(R) = 0).
    g = np.zeros_like(p.r)
    g[1:] = G_SI * p.m_enclosed[1:] * p.rho[1:] / p.r[1:] ** 2
    P_int = -cumulative_trapezoid(g[::-1], p.r[::-1], initial=0.0)[::-1]
    np.testing.assert_allclose(P_int, p.P, atol=1e-5 * p.P[0])
    assert p.P[-1] == 0.0 and np.all(np.diff(p.P) <= 0)
    # Local form away from the centre and the boundary: dP/dr = -G m rho / r^2.
    for _, sl in p.layer_slices():
        r, P, gg = p.r[sl], p.P[sl], g[sl]
        dPdr = np.gradient(P, r)
        inner = slice(3, len(r) - 3)
        np.testing.assert_allclose(dPdr[inner], -gg[inner], rtol=2e-3, atol=1e-4 * gg.max())


def test_earth_eos_and_temperature_consistent(earth):
    p = earth
    for mat_id, sl in p.layer_slices():
        P, _ = evaluate(mat_id, p.rho[sl], p.u[sl])
        np.testing.assert_allclose(P, p.P[sl], atol=1e-6 * p.P[0])
    np.testing.assert_allclose(p.T, 2000.0, rtol=TIGHT)
    # Surface: P(rho_s, u_s) = 0 with rho_s a root near (just below) rho0.
    P_s, _ = evaluate("granite", [p.rho[-1]], [p.u[-1]])
    assert abs(P_s[0]) < 1e-6 * material("granite").A


def test_convergence_in_shells(earth):
    fine = hydrostatic_profile(M_EARTH, 0.3, "iron", "granite", temperature_K=2000.0,
                               n_shells=3000)
    assert fine.radius == pytest.approx(earth.radius, rel=1e-7)
    assert fine.central_pressure == pytest.approx(earth.central_pressure, rel=1e-4)
    assert fine.core_radius == pytest.approx(earth.core_radius, rel=1e-7)


def test_other_configurations():
    # Uniform specific energy: T varies, the planet still balances.
    p = hydrostatic_profile(0.1 * M_EARTH, 0.25, "iron", "basalt", specific_energy=5e5,
                            n_shells=400)
    assert p.m_enclosed[p.material == 100].max() == pytest.approx(0.025 * M_EARTH, rel=1e-12)
    np.testing.assert_allclose(p.u, 5e5)
    assert p.T.max() > p.T.min() >= 0.0
    # No core: single layer.
    q = hydrostatic_profile(0.01 * M_EARTH, 0.0, mantle_material="dunite", temperature_K=500.0,
                            n_shells=200)
    assert q.core_radius == 0.0 and np.all(q.material == 900) and len(q.layer_slices()) == 1
    assert total_mass_simpson(q) == pytest.approx(q.mass, rel=1e-6)
    # A colder planet is smaller.
    cold = hydrostatic_profile(M_EARTH, 0.3, temperature_K=300.0, n_shells=300)
    hot = hydrostatic_profile(M_EARTH, 0.3, temperature_K=2000.0, n_shells=300)
    assert cold.radius < hot.radius


@pytest.mark.parametrize("kwargs, match", [
    (dict(mass_kg=0.0), "mass_kg"),
    (dict(mass_kg=-1.0), "mass_kg"),
    (dict(core_fraction=1.0), "core_fraction"),
    (dict(core_fraction=-0.1), "core_fraction"),
    (dict(core_material="unobtainium"), "allowed materials"),
    (dict(temperature_K=None), "exactly one"),
    (dict(specific_energy=1e6), "exactly one"),
    (dict(temperature_K=-5.0), "temperature_K"),
    (dict(n_shells=50), "n_shells"),
    (dict(temperature_K=None, specific_energy=1e9), "specific_energy"),
])
def test_bad_input(kwargs, match):
    args = dict(mass_kg=M_EARTH, core_fraction=0.3, temperature_K=2000.0, n_shells=200)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        hydrostatic_profile(**args)


@pytest.fixture(scope="module")
def particles(earth):
    return place_particles(earth, 30_000, seed=3)


def test_particle_count_and_mass(earth, particles):
    d = particles
    n = 30_000
    assert d["pos"].shape == (n, 3) and len(d["mass"]) == n
    np.testing.assert_allclose(d["mass"], M_EARTH / n, rtol=1e-14)
    assert d["mass"].sum() == pytest.approx(M_EARTH, rel=1e-12)
    assert np.sum(d["material"] == 100) == round(0.3 * n)
    assert d["shell_count"].sum() == n


def test_particle_enclosed_mass(earth, particles):
    d = particles
    m_p = d["particle_mass"]
    r = np.linalg.norm(d["pos"], axis=1)
    assert r.max() <= earth.radius
    x = np.cbrt(earth.m_enclosed / earth.mass)
    edges = d["shell_edges"]
    # At every shell edge: particle mass inside = profile mass inside, within m_p / 2
    # (+ interpolation error of m(r) in the profile's mass coordinate).
    m_edge = earth.mass * np.interp(edges, earth.r, x) ** 3
    inside = m_p * np.searchsorted(np.sort(r), edges, side="right")
    assert np.max(np.abs(inside - m_edge)) <= 0.5 * m_p + 1e-6 * earth.mass
    # At arbitrary radii: within half the largest shell + one particle.
    probe = np.linspace(0.05, 0.99, 50) * earth.radius
    m_probe = earth.mass * np.interp(probe, earth.r, x) ** 3
    inside = m_p * np.searchsorted(np.sort(r), probe, side="right")
    assert np.max(np.abs(inside - m_probe)) <= (0.5 * d["shell_count"].max() + 1) * m_p
    # Shell thickness ~ local particle spacing (m_p / rho)^(1/3).
    dr = np.diff(edges)
    rho_mid = np.interp(d["shell_radius"], earth.r, earth.rho)
    ratio = dr / np.cbrt(m_p / rho_mid)
    assert 0.7 < ratio.min() and ratio.max() < 1.4


def test_particle_fields_and_layers(earth, particles):
    d = particles
    r = np.linalg.norm(d["pos"], axis=1)
    core = d["material"] == 100
    assert np.all(r[core] <= earth.core_radius) and np.all(r[~core] >= earth.core_radius)
    assert set(np.unique(d["material"])) == {100, 101}
    # rho, u, T follow the profile (per layer).
    for mat_id, sl in earth.layer_slices():
        sel = d["material"] == mat_id
        np.testing.assert_allclose(d["rho"][sel], np.interp(r[sel], earth.r[sl], earth.rho[sl]),
                                   rtol=1e-3)
        np.testing.assert_allclose(d["u"][sel], np.interp(r[sel], earth.r[sl], earth.u[sl]),
                                   rtol=1e-3)
    np.testing.assert_allclose(d["T"], 2000.0, rtol=TIGHT)


def test_shell_points_near_uniform(particles):
    d = particles
    r = np.linalg.norm(d["pos"], axis=1)
    j = int(np.argmax(d["shell_count"]))
    sel = np.isclose(r, d["shell_radius"][j], rtol=1e-12)
    assert sel.sum() == d["shell_count"][j]
    v = d["pos"][sel] / r[sel, None]
    assert np.linalg.norm(v.mean(axis=0)) < 5.0 / sel.sum()  # no dipole
    # Nearest-neighbour angular distances nearly equal (near-equal-area points).
    dots = v @ v.T
    np.fill_diagonal(dots, -2.0)
    nn = np.arccos(np.clip(dots.max(axis=1), -1, 1))
    assert nn.std() / nn.mean() < 0.15


def test_placement_seed_and_errors(earth):
    a = place_particles(earth, 2000, seed=1)
    b = place_particles(earth, 2000, seed=1)
    c = place_particles(earth, 2000, seed=2)
    np.testing.assert_array_equal(a["pos"], b["pos"])
    assert not np.allclose(a["pos"], c["pos"])
    np.testing.assert_allclose(np.linalg.norm(a["pos"], axis=1),
                               np.linalg.norm(c["pos"], axis=1))
    for bad in (99, 0, -5, 150.5):
        with pytest.raises(ValueError, match="n="):
            place_particles(earth, bad)
    with pytest.raises(ValueError, match="profile"):
        place_particles({"r": [0, 1]}, 1000)
    assert isinstance(earth, PlanetProfile)


# ------------------------------------------- the profile as an SPH sum sees it
def _m4(q):
    """Cubic spline shape (Monaghan & Lattanzio 1985), written out here independently of the code's."""
    return np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2, 0.25 * (2 - q) ** 3, 0.0))


def test_smoothed_profile_of_a_quadratic_and_a_uniform_sphere():
    """rho = r^2 = |x|^2: the kernel average adds h^2 <q^2>_W, <q^2>_W = 4 int q^4 f(q) dq (sigma = 1/pi).

    A uniform sphere: rho_W = rho0 where the kernel sits inside, rho0/2 at the surface for h << R
    (a plane cuts the kernel in half)."""
    from taichi_sph.analysis.profile import smoothed_profile_density

    q = np.linspace(0, 2, 200001)
    second_moment = 4.0 * simpson(q**4 * _m4(q), x=q)
    r_prof = np.linspace(0, 10.0, 4001)
    r = np.array([0.0, 0.3, 1.0, 2.5, 5.0])
    h = np.array([0.2, 0.5, 0.3, 0.7, 1.0])
    got = smoothed_profile_density(r_prof, r_prof**2, r, h)
    np.testing.assert_allclose(got, r**2 + second_moment * h**2, rtol=2e-4, atol=1e-4 * h.min() ** 2)

    uniform = smoothed_profile_density([0.0, 1.0], [3.0, 3.0], [0.0, 0.5, 1.0, 2.0], [0.1, 0.2, 0.005, 0.1])
    np.testing.assert_allclose(uniform, [3.0, 3.0, 1.5, 0.0], rtol=3e-3, atol=1e-12)
    with pytest.raises(ValueError, match="non-decreasing"):
        smoothed_profile_density([0.0, 1.0, 0.5], [1.0, 1.0, 1.0], [0.1], [0.1])


def test_profile_errors_of_particles_on_the_profile(earth, particles):
    """Particles exactly on the profile with their SPH densities from a brute-force M4 sum: the
    smoothed-profile error is small (what is left is placement noise), the raw one is not."""
    from scipy.spatial import cKDTree

    from taichi_sph.analysis.profile import profile_errors

    d = place_particles(earth, 4000, seed=0)
    x, m = d["pos"] / R_EARTH, d["mass"] / M_EARTH
    h = 1.2 * np.cbrt(m / (d["rho"] / (M_EARTH / R_EARTH**3)))
    tree = cKDTree(x)
    rho = np.empty(len(x))
    for i, nb in enumerate(tree.query_ball_point(x, 2 * h)):
        dist = np.linalg.norm(x[nb] - x[i], axis=1)
        rho[i] = np.sum(m[nb] * _m4(dist / h[i])) / (np.pi * h[i] ** 3)
    err = profile_errors(earth.r / R_EARTH, earth.rho / (M_EARTH / R_EARTH**3), x=x, m=m, rho=rho, h=h,
                         radius=earth.radius / R_EARTH, core_radius=earth.core_radius / R_EARTH)
    assert err["smoothed"] < 0.01 and err["all"] > 5 * err["smoothed"], err  # measured 0.0054, 0.062
