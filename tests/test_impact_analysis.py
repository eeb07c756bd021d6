"""Post-impact classification (taichi_sph.analysis.impact) on constructed snapshots.

A uniform 1 M_E, 1 R_E sphere at rest (PLANETARY units: M_earth, R_earth, hour) with
test populations whose fate is known analytically: circular orbits at 3 R_E (disk),
hyperbolic trajectories (escaping), plunging orbits with periapsis 0.3 R_E (planet)
and a tight, co-moving clump of one lunar mass at 5 R_E (disk + largest clump).
"""
import math

import numpy as np
import pytest

from taichi_sph.analysis.impact import (
    DISK,
    ESCAPING,
    PLANET,
    ImpactResult,
    classify,
    impact_metrics,
)
from taichi_sph.units import L_EM, M_EARTH, M_MOON, PLANETARY

G = PLANETARY.G
LUNAR = M_MOON / M_EARTH  # one lunar mass in M_earth
IRON, GRANITE = 100, 101


def _ball(rng, n, radius):
    """n points uniform in a ball (rejection sampling)."""
    out = []
    while len(out) < n:
        p = rng.uniform(-1.0, 1.0, size=(2 * n, 3))
        out.extend(p[np.einsum("ij,ij->i", p, p) <= 1.0])
    return radius * np.asarray(out[:n])


def _circular(pos, M=1.0):
    """Velocity of a circular orbit in the plane containing z-hat x r (or x-hat if r // z)."""
    r = np.linalg.norm(pos, axis=1, keepdims=True)
    t = np.cross(np.array([0.0, 0.0, 1.0]), pos)
    bad = np.linalg.norm(t, axis=1) < 1e-12 * r[:, 0]
    t[bad] = np.cross(pos[bad], np.array([0.0, 1.0, 0.0]))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return t * np.sqrt(G * M / r)


def _apocentre_speed(r_a, q, M=1.0):
    return math.sqrt(2.0 * G * M * q / (r_a * (r_a + q)))


def build_scene(seed=1):
    """Return (pos, vel, mass, material, origin, groups) with groups naming index ranges."""
    rng = np.random.default_rng(seed)
    parts, groups, start = [], {}, 0

    def add(name, p, v, m, mat, org):
        nonlocal start
        parts.append((p, v, m, mat, org))
        groups[name] = np.arange(start, start + len(p))
        start += len(p)

    # planet: 3000 particles, symmetric about the origin so its centre of mass is exactly 0
    half = _ball(rng, 1500, 1.0)
    p = np.vstack([half, -half])
    r = np.linalg.norm(p, axis=1)
    add("planet", p, np.zeros_like(p), np.full(3000, 1.0 / 3000),
        np.where(r < 0.5, IRON, GRANITE), np.zeros(3000, int))

    # (a) ring of 40 at 3 R_E on circular orbits: 0.5 lunar masses, 4 iron, 10 from the target
    ang = 2 * np.pi * np.arange(40) / 40
    p = 3.0 * np.column_stack([np.cos(ang), np.sin(ang), np.zeros(40)])
    mat = np.full(40, GRANITE)
    mat[:4] = IRON
    org = np.ones(40, int)
    org[4:14] = 0
    add("ring", p, _circular(p), np.full(40, 0.5 * LUNAR / 40), mat, org)

    # (b) 10 particles at 2 R_E leaving at 1.5 v_esc: 0.3 lunar masses
    d = rng.normal(size=(10, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 2] = np.abs(d[:, 2]) + 0.5  # keep them away from the ring's plane
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    vesc = math.sqrt(2 * G / 2.0)
    add("escaping", 2.0 * d, 1.5 * vesc * d,
        np.full(10, 0.03 * LUNAR), np.full(10, GRANITE), np.ones(10, int))

    # (c) 10 antipodal pairs at apocentre 4 R_E, periapsis 0.3 R_E (bound, plunging): planet
    ang = 2 * np.pi * (np.arange(10) + 0.5) / 20
    p = 4.0 * np.column_stack([np.cos(ang), np.sin(ang), np.zeros(10)])
    t = np.column_stack([-np.sin(ang), np.cos(ang), np.zeros(10)])
    v = _apocentre_speed(4.0, 0.3) * t
    add("plunging", np.vstack([p, -p]), np.vstack([v, -v]), np.full(20, 1e-6),
        np.full(20, GRANITE), np.ones(20, int))

    # (d) tight clump of 60, one lunar mass, radius 0.05 R_E, at 5 R_E on a circular orbit
    c = np.array([0.0, 0.0, 5.0])
    p = c + _ball(rng, 60, 0.05)
    v = np.tile(_circular(c[None, :])[0], (60, 1))
    add("clump", p, v, np.full(60, LUNAR / 60), np.full(60, GRANITE), np.ones(60, int))

    pos, vel, mass, mat, org = (np.concatenate([q[i] for q in parts]) for i in range(5))
    return pos, vel, mass, mat.astype(int), org.astype(int), groups


@pytest.fixture(scope="module")
def scene():
    return build_scene()


@pytest.fixture(scope="module")
def result(scene):
    pos, vel, mass, mat, org, _ = scene
    return classify(pos, vel, mass, G=G, material=mat, origin=org)


def test_labels_of_known_orbits(scene, result):
    groups = scene[5]
    lab = result.labels
    assert isinstance(result, ImpactResult)
    assert np.all(lab[groups["planet"]] == PLANET)
    assert np.all(lab[groups["plunging"]] == PLANET)
    assert np.all(lab[groups["ring"]] == DISK)
    assert np.all(lab[groups["clump"]] == DISK)
    assert np.all(lab[groups["escaping"]] == ESCAPING)
    assert result.converged
    assert result.n_disk == 100 and result.n_escaping == 10 and result.n_planet == 3020


def test_masses_fractions_and_metrics(scene, result):
    pos, vel, mass, _, _, groups = scene
    m = impact_metrics(result, PLANETARY)
    assert set(m) >= {
        "disk_mass_lunar", "disk_iron_fraction", "disk_impactor_fraction",
        "escaping_mass_lunar", "angular_momentum_LEM", "largest_clump_mass_lunar",
        "planet_mass_earth", "planet_radius_earth", "n_disk", "n_escaping",
    }
    assert m["disk_mass_lunar"] == pytest.approx(1.5, rel=1e-12)
    assert m["escaping_mass_lunar"] == pytest.approx(0.3, rel=1e-12)
    assert m["largest_clump_mass_lunar"] == pytest.approx(1.0, rel=1e-12)
    assert result.largest_clump_n == 60
    assert m["disk_iron_fraction"] == pytest.approx((4 / 40 * 0.5) / 1.5, rel=1e-12)
    assert m["disk_impactor_fraction"] == pytest.approx((1.5 - 10 / 40 * 0.5) / 1.5, rel=1e-12)
    assert m["planet_mass_earth"] == pytest.approx(1.0 + 20e-6, rel=1e-12)
    # R_p = r_90 / 0.9^(1/3): exact for a uniform sphere up to sampling noise
    assert m["planet_radius_earth"] == pytest.approx(1.0, abs=0.02)
    assert (m["n_disk"], m["n_escaping"]) == (100, 10)
    # angular momentum of the bound particles: planet at rest at the origin, so about 0
    idx = np.concatenate([groups["ring"], groups["plunging"], groups["clump"]])
    L = (mass[idx, None] * np.cross(pos[idx], vel[idx])).sum(axis=0)
    np.testing.assert_allclose(result.bound_angular_momentum_vector, L, rtol=1e-9, atol=1e-15)
    expected = np.linalg.norm(L) * PLANETARY.angular_momentum / L_EM
    assert m["angular_momentum_LEM"] == pytest.approx(expected, rel=1e-9)
    # analytic: ring m 3 v_c + plunging m r_a v_apo (both along z), clump (along y)
    Lz = 0.5 * LUNAR * 3 * math.sqrt(G / 3) + 20e-6 * 4 * _apocentre_speed(4.0, 0.3)
    Ly = LUNAR * 5 * math.sqrt(G / 5)
    assert result.bound_angular_momentum == pytest.approx(math.hypot(Lz, Ly), rel=1e-3)


def test_translation_and_boost_invariance(scene, result):
    pos, vel, mass, mat, org, _ = scene
    shift = np.array([37.0, -12.5, 80.0])
    boost = np.array([3.0, -1.0, 0.5])
    r2 = classify(pos + shift, vel + boost, mass, G=G, material=mat, origin=org)
    np.testing.assert_array_equal(r2.labels, result.labels)
    for name in ("planet_mass", "planet_radius", "disk_mass", "escaping_mass",
                 "largest_clump_mass", "disk_iron_fraction", "disk_impactor_fraction"):
        assert getattr(r2, name) == pytest.approx(getattr(result, name), rel=1e-9), name
    assert r2.bound_angular_momentum == pytest.approx(result.bound_angular_momentum, rel=1e-7)
    np.testing.assert_allclose(r2.planet_position, result.planet_position + shift, atol=1e-9)
    np.testing.assert_allclose(r2.planet_velocity, result.planet_velocity + boost, atol=1e-9)


def test_particle_order_does_not_matter(scene, result):
    pos, vel, mass, mat, org, _ = scene
    perm = np.random.default_rng(7).permutation(len(mass))
    r2 = classify(pos[perm], vel[perm], mass[perm], G=G, material=mat[perm], origin=org[perm])
    np.testing.assert_array_equal(r2.labels, result.labels[perm])
    assert r2.disk_mass == pytest.approx(result.disk_mass, rel=1e-12)


def test_iteration_converges(scene, result):
    pos, vel, mass, mat, org, _ = scene
    # the plunging particles lie outside the first guess (r0 ~ R_E): one pass is not enough
    one = classify(pos, vel, mass, G=G, max_iter=1)
    assert one.n_iter == 1 and not one.converged
    assert result.converged and 2 <= result.n_iter <= 5
    # the converged membership is a fixed point: classifying again changes nothing
    again = classify(pos, vel, mass, G=G, material=mat, origin=org, max_iter=result.n_iter)
    assert again.converged
    np.testing.assert_array_equal(again.labels, result.labels)


def test_a_eq_versus_periapsis_criterion():
    rng = np.random.default_rng(3)
    half = _ball(rng, 1000, 1.0)
    p = np.vstack([half, -half])
    # bound orbit with periapsis 0.7 R_E and apocentre 5 R_E: a_eq = 2 q r_a/(q + r_a) = 1.23 R_E
    q, ra = 0.7, 5.0
    pos = np.vstack([p, [[ra, 0.0, 0.0]]])
    vel = np.vstack([np.zeros_like(p), [[0.0, _apocentre_speed(ra, q), 0.0]]])
    mass = np.concatenate([np.full(2000, 1 / 2000), [1e-9]])
    assert classify(pos, vel, mass, G=G).labels[-1] == DISK
    assert classify(pos, vel, mass, G=G, criterion="periapsis").labels[-1] == PLANET


def test_planet_density_sets_radius(scene):
    pos, vel, mass, _, _, groups = scene
    rho = 3.0 / (4 * math.pi * 1.1**3)  # a 1 M_E planet of radius 1.1 R_E
    r = classify(pos, vel, mass, G=G, planet_density=rho)
    assert r.planet_radius == pytest.approx(1.1 * (1 + 20e-6) ** (1 / 3), rel=1e-12)
    assert np.all(r.labels[groups["ring"]] == DISK)


def test_unbound_group_is_not_a_clump(scene):
    pos, vel, mass, mat, org, groups = scene
    rng = np.random.default_rng(11)
    # a tight but exploding group of 2 lunar masses: FoF links it, the energy check rejects it
    c = np.array([0.0, 0.0, -6.0])
    off = _ball(rng, 40, 0.05)
    m_g = 2 * LUNAR
    v_int = 10 * math.sqrt(G * m_g / 0.05)
    dv = off / np.linalg.norm(off, axis=1, keepdims=True) * v_int
    v = _circular(c[None, :])[0] + dv
    pos2 = np.vstack([pos, c + off])
    vel2 = np.vstack([vel, v])
    mass2 = np.concatenate([mass, np.full(40, m_g / 40)])
    r = classify(pos2, vel2, mass2, G=G)
    assert r.largest_clump_mass == pytest.approx(LUNAR, rel=1e-12)
    r_nocheck = classify(pos2, vel2, mass2, G=G, check_clump_bound=False)
    # without the check the group counts; its centre of mass moves at ~v_int / sqrt(40): it escapes
    assert max(r_nocheck.largest_clump_mass, r_nocheck.largest_escaping_clump_mass) == pytest.approx(m_g, rel=1e-12)
    # a linking length shorter than the clump's spacing finds no clump
    assert classify(pos, vel, mass, G=G, linking_length=1e-4).largest_clump_mass == 0.0


def test_missing_material_and_origin_give_undefined_fractions(scene):
    pos, vel, mass, _, _, _ = scene
    r = classify(pos, vel, mass, G=G)
    assert math.isnan(r.disk_iron_fraction) and math.isnan(r.disk_impactor_fraction)
    m = impact_metrics(r, PLANETARY)
    assert m["disk_iron_fraction"] is None and m["disk_impactor_fraction"] is None
    assert m["disk_mass_lunar"] == pytest.approx(1.5, rel=1e-12)


def test_units_are_consistent_in_si(scene, result):
    """Same snapshot in SI (G = 6.674e-11): identical labels and physical metrics."""
    from taichi_sph.units import UnitSystem

    pos, vel, mass, mat, org, _ = scene
    si = UnitSystem("SI", 1.0, 1.0, 1.0)
    r = classify(pos * PLANETARY.length_m, vel * PLANETARY.velocity, mass * PLANETARY.mass_kg,
                 G=si.G, material=mat, origin=org)
    np.testing.assert_array_equal(r.labels, result.labels)
    a, b = impact_metrics(r, si), impact_metrics(result, PLANETARY)
    for k, v in b.items():
        assert a[k] == pytest.approx(v, rel=1e-9), k


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"vel": np.zeros((5, 3))}, "vel"),
        ({"mass": np.ones(5)}, "mass"),
        ({"pos": np.zeros((10, 2))}, "pos"),
        ({"G": 0.0}, "G"),
        ({"G": -1.0}, "G"),
        ({"G": float("nan")}, "G"),
        ({"material": np.zeros(3, int)}, "material"),
        ({"origin": np.zeros(11, int)}, "origin"),
        ({"max_iter": 0}, "max_iter"),
        ({"planet_density": -2.0}, "planet_density"),
        ({"criterion": "hill"}, "criterion"),
        ({"mass": -np.ones(10)}, "mass"),
    ],
)
def test_bad_input_raises(kwargs, name):
    args = {"pos": np.random.default_rng(0).normal(size=(10, 3)), "vel": np.zeros((10, 3)),
            "mass": np.ones(10), "G": G}
    args.update(kwargs)
    pos, vel, mass = args.pop("pos"), args.pop("vel"), args.pop("mass")
    with pytest.raises(ValueError, match=name):
        classify(pos, vel, mass, **args)


def test_metrics_rejects_bad_arguments(result):
    with pytest.raises(ValueError, match="units"):
        impact_metrics(result, "planetary")
    with pytest.raises(ValueError, match="result"):
        impact_metrics({}, PLANETARY)


def test_escaping_clump_is_reported_apart_from_the_orbiting_one(scene):
    """A tight self-bound clump of 3 lunar masses leaving at 3 escape speeds is the largest escaping
    clump; the largest (orbiting) clump stays the 1-lunar-mass one of the scene."""
    pos, vel, mass, mat, org, groups = scene
    rng = np.random.default_rng(12)
    c = np.array([0.0, 8.0, 0.0])
    off = _ball(rng, 60, 0.03)
    m_c = 3 * LUNAR
    v_esc = math.sqrt(2 * G * mass.sum() / np.linalg.norm(c))
    pos2 = np.vstack([pos, c + off])
    vel2 = np.vstack([vel, np.tile([3 * v_esc, 0.0, 0.0], (60, 1))])
    mass2 = np.concatenate([mass, np.full(60, m_c / 60)])
    r = classify(pos2, vel2, mass2, G=G)
    assert r.largest_clump_mass == pytest.approx(LUNAR, rel=1e-12)
    assert r.largest_escaping_clump_mass == pytest.approx(m_c, rel=1e-12) and r.largest_escaping_clump_n == 60
    assert impact_metrics(r, PLANETARY)["largest_escaping_clump_mass_lunar"] == pytest.approx(
        m_c * PLANETARY.mass_kg / M_MOON, rel=1e-12)


def test_remnant_report_on_a_constructed_snapshot(tmp_path):
    """tools/remnant_report.py: a granite ball at rest plus 1% of the mass escaping at 5 R_E."""
    import sys as _sys
    from pathlib import Path as _Path

    from taichi_sph.io.snapshot import write_snapshot

    _sys.path.insert(0, str(_Path(__file__).resolve().parents[1] / "tools"))
    from remnant_report import remnant_report

    rng = np.random.default_rng(3)
    n_ball, n_out = 990, 10
    ball = _ball(rng, n_ball, 1.0)
    out = np.tile([5.0, 0.0, 0.0], (n_out, 1)) + 0.01 * rng.normal(size=(n_out, 3))
    x = np.vstack([ball, out])
    v = np.zeros_like(x)
    v[n_ball:, 0] = 3.0 * math.sqrt(2 * G / 5.0)  # three times the escape speed at 5 R_E
    n = n_ball + n_out
    m = np.full(n, 1.0 / n)
    path = tmp_path / "snapshot_0001.hdf5"
    write_snapshot(path, {"Coordinates": x, "Velocities": v, "Masses": m, "SmoothingLengths": np.full(n, 0.1),
                          "InternalEnergies": np.full(n, 1e-3), "ParticleIDs": np.arange(n),
                          "Densities": np.full(n, 0.24), "Pressures": np.zeros(n), "MaterialIDs": np.full(n, 101)},
                   time=1.0, units=PLANETARY, dim=3, box_size=None, parameters={}, run_name="t")
    r = remnant_report(path)
    assert r["bound_mass_largest_remnant_M_E"] == pytest.approx(0.99, rel=1e-9)
    assert r["mass_fraction_beyond_2R_E"] == pytest.approx(0.01, rel=1e-9)
    assert r["granite_bound_fraction"] == pytest.approx(0.99, rel=1e-9)
    assert r["max_density_kg_m3"] == pytest.approx(0.24 * PLANETARY.density, rel=1e-12)


def test_without_the_clump_search_the_same_disk(scene, result):
    """``clumps=False`` (the monitor's second criterion) skips only the clump search."""
    pos, vel, mass, mat, org, _ = scene
    r = classify(pos, vel, mass, G=G, material=mat, origin=org, clumps=False)
    assert np.array_equal(r.labels, result.labels) and r.disk_mass == result.disk_mass
    assert r.largest_clump_mass == r.largest_escaping_clump_mass == 0.0 and r.largest_clump_n == 0
    assert result.largest_clump_mass > 0.0


def test_given_potential_finds_the_same_planet(scene, result):
    """A run's own potential (here the exact softened direct sum) seeds step 1 instead of the sampled
    estimate: the same converged classification."""
    pos, vel, mass, mat, org, _ = scene
    d = pos[:, None, :] - pos[None, :, :]
    inv = 1.0 / np.sqrt(np.einsum("ijk,ijk->ij", d, d) + 0.01**2)
    np.fill_diagonal(inv, 0.0)
    phi = -G * inv @ mass
    r = classify(pos, vel, mass, G=G, material=mat, origin=org, potential=phi)
    assert np.array_equal(r.labels, result.labels) and r.converged
    assert r.disk_mass == result.disk_mass and r.largest_clump_mass == result.largest_clump_mass
    with pytest.raises(ValueError, match="potential"):
        classify(pos, vel, mass, G=G, potential=phi[:-1])


def test_pair_sums_match_the_direct_loop():
    """The blocked matrix-product pair sums (bound energy, sampled potential) equal an explicit
    double loop, far from the origin too (positions are taken about the sources' mean)."""
    from taichi_sph.analysis import impact

    rng = np.random.default_rng(5)
    pos = 100.0 + rng.normal(size=(300, 3))
    vel = rng.normal(size=(300, 3))
    m = rng.uniform(0.5, 1.5, 300)
    eps = 0.05
    pot = 0.0
    for i in range(300):
        for j in range(i + 1, 300):
            pot -= G * m[i] * m[j] / math.sqrt(np.sum((pos[i] - pos[j]) ** 2) + eps**2)
    vc = (m[:, None] * vel).sum(0) / m.sum()
    kin = 0.5 * np.sum(m * np.sum((vel - vc) ** 2, axis=1))
    old_block = impact._MAX_PAIR_BLOCK
    try:
        impact._MAX_PAIR_BLOCK = 7 * 300 + 5  # several row blocks, the last one short
        assert impact._bound_energy(pos, vel, m, G, eps) == pytest.approx(kin + pot, rel=1e-10)
    finally:
        impact._MAX_PAIR_BLOCK = old_block
    targets = pos[:17]
    direct = np.array([np.sum(m / np.sqrt(np.sum((t - pos) ** 2, axis=1) + eps**2)) for t in targets])
    np.testing.assert_allclose(impact._inverse_distance_sums(targets, pos, m, eps), direct, rtol=1e-10)
