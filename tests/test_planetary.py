"""Planetary scenes end to end: a settled planet stays settled, a small impact conserves
what it must and reports the seed's metrics, the Kepler orbit keeps its energy, and
WoMa/SWIFT initial-condition files run as they are."""
import json

import h5py
import numpy as np
import pytest

import taichi_sph as ts
from taichi_sph.recipes.planet import settled_planet
from taichi_sph.units import M_EARTH, M_MOON, PLANETARY

IMPACT_KEYS = ("disk_mass_lunar", "disk_iron_fraction", "disk_impactor_fraction", "escaping_mass_lunar",
               "angular_momentum_LEM", "largest_clump_mass_lunar")


def test_settled_planet_stays_in_equilibrium(tmp_path):
    sim = ts.Simulation.from_scene("planet", n=600, t_end=5.0, n_snapshots=5, progress=False)
    summary = sim.run(out=tmp_path)
    history = summary["error_history"]
    assert len(history) == 6 and history[-1]["time"] == pytest.approx(5.0)
    assert max(h["rms_speed_over_vesc"] for h in history) < 0.01
    # Within 2% of the hydrostatic profile away from the surface and the core boundary, for all
    # 5 h (measured 0.19-0.34%; 6.2-6.6% when the settling was left to heat the core).
    assert max(h["profile_error_interior"] for h in history) < 0.02
    # The layers within a kernel of the surface and of the core boundary: against the profile as
    # the SPH sum sees it (measured 2.6%) and over all particles (7.0%), steady for 5 h.
    assert max(h["profile_error_smoothed"] for h in history) < 0.04
    assert abs(history[-1]["profile_error_smoothed"] - history[0]["profile_error_smoothed"]) < 0.002
    assert abs(history[-1]["profile_error_all"] - history[0]["profile_error_all"]) < 0.005
    # settled at the profile's 2000 K: no hot core (the same planet settled with the energy
    # equation on had 16,000 K at its centre)
    with h5py.File(tmp_path / "snapshot_0000.hdf5") as f:
        T = f["PartType0/Temperatures"][:]
    assert np.median(T) == pytest.approx(2000.0, rel=1e-3) and T.max() < 2100.0, (np.median(T), T.max())
    cons = summary["conservation"]  # measured 2026-12-20: energy 4.2e-6, momentum 3e-13
    assert cons["mass"] == 0.0 and cons["energy"] < 2e-5 and cons["momentum"] < 2e-12
    assert "gravity" in summary["modules"] and "tillotson" in summary["modules"]


def test_small_impact_conserves_and_reports(tmp_path):
    sim = ts.Simulation.from_scene("benz1986", n=600, t_end=3.0, n_snapshots=3, progress=False)
    summary = sim.run(out=tmp_path)
    assert summary["status"] == "completed"
    cons = summary["conservation"]  # measured 2026-12-20: energy 2.2e-3, angular momentum 2.6e-8, momentum 1.8e-13
    assert cons["mass"] == 0.0
    assert cons["energy"] < 5e-3
    assert cons["angular_momentum"] < 2e-7
    assert cons["momentum"] < 2e-12
    for key in IMPACT_KEYS:
        assert key in summary["impact"]
    assert len(summary["impact_history"]) == 4
    p = sim.particles()
    # the classification accounts for every particle: planet + disk + escaping = the total mass
    imp = summary["impact"]
    lunar = M_MOON / M_EARTH
    total = float(p["m"].sum())
    assert imp["planet_mass_earth"] + (imp["disk_mass_lunar"] + imp["escaping_mass_lunar"]) * lunar == (
        pytest.approx(total, rel=1e-9))
    assert 0.9 < imp["planet_mass_earth"] <= total  # 3 h after contact the target has absorbed the core
    assert imp["n_disk"] >= 0 and imp["n_escaping"] >= 0
    assert imp["disk_iron_fraction"] is None or 0.0 <= imp["disk_iron_fraction"] <= 1.0
    assert set(np.unique(p["origin"])) == {0, 1}
    assert set(np.unique(p["mat"])) == {100, 101}
    with h5py.File(tmp_path / "snapshot_0003.hdf5") as f:
        assert f["Header"].attrs["Time"][0] == pytest.approx(3.0)
        assert {"MaterialIDs", "Potentials", "Origins", "Temperatures"} <= set(f["PartType0"])
    geometry = summary["setup"]["geometry"]
    assert geometry["t_before"] == pytest.approx(1.0)
    # the real run's last snapshot renders: not blank, the two bodies' materials in two colours
    from matplotlib.image import imread

    from taichi_sph.render import render_snapshot

    png = render_snapshot(tmp_path / "snapshot_0003.hdf5", tmp_path / "last.png", color="material",
                          window_size=(640, 480))
    img = (imread(str(png))[..., :3] * 255).astype(int)
    assert img.var() > 100.0
    fg = np.abs(img - img[-1, -1]).sum(axis=-1) > 60
    codes, counts = np.unique((img[fg] // 64) @ np.array([16, 4, 1]), return_counts=True)
    assert (counts >= 0.02 * fg.sum()).sum() >= 2


def test_orbit_keeps_energy_and_builds_no_hydro(tmp_path):
    sim = ts.Simulation.from_scene("orbit", steps_per_orbit=1000, n_snapshots=2, progress=False)
    summary = sim.run(out=tmp_path)
    assert summary["modules"] == ["gravity", "softening_cubic_spline", "leapfrog"]
    assert sim.system.hydro is None and not sim.system.p.has("rho")
    assert summary["error"]["energy_error"] < 1e-6
    assert summary["error"]["phase_error"] < 0.05


def test_ic_file_runs_a_woma_style_file(tmp_path):
    body = settled_planet(0.1, 0.3, n=300, temperature=2000.0)
    path = tmp_path / "woma.hdf5"
    cgs = {"M": PLANETARY.mass_kg * 1e3, "L": PLANETARY.length_m * 1e2, "t": PLANETARY.time_s}
    with h5py.File(path, "w") as f:  # the layout WoMa writes: singular names, cgs units
        g = f.create_group("PartType0")
        g["Coordinates"] = body.x * cgs["L"]
        g["Velocities"] = body.v * cgs["L"] / cgs["t"]
        g["Masses"] = body.m * cgs["M"]
        g["InternalEnergy"] = body.u * (cgs["L"] / cgs["t"]) ** 2
        g["SmoothingLength"] = body.h * cgs["L"]
        g["Density"] = np.full(body.n, 3.0)
        g["MaterialIDs"] = body.mat
        g["ParticleIDs"] = np.arange(body.n)
        u = f.create_group("Units")
        for name, value in (("Unit mass in cgs (U_M)", 1.0), ("Unit length in cgs (U_L)", 1.0),
                            ("Unit time in cgs (U_t)", 1.0), ("Unit current in cgs (U_I)", 1.0),
                            ("Unit temperature in cgs (U_T)", 1.0)):
            u.attrs[name] = value
    sim = ts.Simulation.from_scene("ic_file", ic=str(path), t_end=0.2, n_snapshots=1, progress=False)
    assert np.allclose(sim.particles()["x"], body.x, rtol=1e-10, atol=1e-12)
    summary = sim.run(out=tmp_path / "run")
    assert summary["status"] == "completed" and "impact" in summary
    with pytest.raises(ValueError, match="ic is required"):
        ts.Simulation.from_scene("ic_file", progress=False)


def test_impact_from_earlier_relaxed_bodies(tmp_path):
    """target_ic / impactor_ic take a snapshot written by an earlier run."""
    first = ts.Simulation.from_scene("planet", mass=0.1, n=300, t_end=0.1, n_snapshots=1, progress=False)
    first.run(out=tmp_path / "small")
    snap = tmp_path / "small" / "snapshot_0001.hdf5"
    sim = ts.Simulation.from_scene("benz1986", n=600, target_ic=str(snap), impactor_ic=str(snap), t_end=0.05,
                                   n_snapshots=1, progress=False)
    p = sim.particles()
    assert len(p["m"]) == 600
    summary = sim.run()
    assert summary["status"] == "completed"
    assert json.loads(json.dumps(summary["impact"], default=str))


# ------------------------------------------------------------------ relaxation switches
def _granite_cloud(**relaxation):
    """400 granite particles, random in a cube of 0.4 R_E (densities around and above rho0), one
    evaluation of the rates with a relaxation switch of Physics on."""
    from taichi_sph.eos.tillotson import Tillotson

    rng = np.random.default_rng(7)
    n = 400
    side = 0.4
    rho_mean = 4000.0 / PLANETARY.density  # kg/m^3 -> internal: compressed granite (rho0 = 2680)
    particles = {"x": rng.uniform(0, side, (n, 3)), "v": rng.normal(scale=0.1, size=(n, 3)),
                 "m": np.full(n, rho_mean * side**3 / n), "h": np.full(n, 0.1), "u": rng.uniform(0.5, 2.0, n) * 1e-3,
                 "mat": np.full(n, 101, np.int32)}
    physics = ts.Physics(dim=3, eos=Tillotson([101]), **relaxation)
    sim = ts.Simulation(ts.Setup(physics=physics, particles=particles, t_end=0.1, units=PLANETARY), progress=False)
    sim.system.rates()
    return particles, sim.particles(), physics


def test_fixed_temperature_sets_u_from_density_and_holds_it():
    from taichi_sph.eos import energy_from_temperature

    _, p, physics = _granite_cloud(fixed_temperature=2000.0)
    assert "fixed_temperature" in physics.modules()
    assert np.all(p["dudt"] == 0.0)
    rho_si = p["rho"] * PLANETARY.density
    assert rho_si.max() > 2680.0 > rho_si.min()  # both sides of rho0: the cold energy is on and off
    expected = energy_from_temperature("granite", rho_si, np.full_like(rho_si, 2000.0))
    np.testing.assert_allclose(p["u"] * PLANETARY.specific_energy, expected, rtol=1e-12)


def test_fixed_energy_holds_u():
    start, p, physics = _granite_cloud(fixed_energy=True)
    assert "fixed_energy" in physics.modules()
    assert np.all(p["dudt"] == 0.0) and np.array_equal(p["u"], start["u"])
    _, free, _ = _granite_cloud()
    assert np.any(free["dudt"] != 0.0)  # without the switch the same cloud heats and cools


@pytest.mark.parametrize("kwargs, match", [
    ({"fixed_temperature": -5.0}, r"fixed_temperature=-5.0: allowed range is \(0, inf\) K"),
    ({"fixed_temperature": 2000.0, "fixed_energy": True}, "choose at most one"),
    ({"fixed_temperature": 2000.0, "eos": "ideal"}, "needs hydro with an EOS that has a temperature"),
    ({"fixed_energy": True, "hydro": False}, "fixed_energy needs hydro"),
])
def test_relaxation_switches_checked(kwargs, match):
    from taichi_sph.eos.ideal_gas import IdealGas
    from taichi_sph.eos.tillotson import Tillotson

    kwargs = dict(kwargs)
    eos = IdealGas(5 / 3) if kwargs.pop("eos", None) == "ideal" else Tillotson([101])
    with pytest.raises(ValueError, match=match):
        ts.Physics(dim=3, eos=None if kwargs.get("hydro") is False else eos, **kwargs)


def test_planet_radius_from_its_own_density_profile():
    """On a settled 1 M_E planet (N = 600) the SPH-volume radius of classify(density=...) is within
    2% of the hydrostatic profile's radius (measured 0.985 of it); the mass-fraction estimate
    r_90 0.9^(-1/3), which assumes a uniform sphere, is 0.864 of it."""
    from taichi_sph.analysis.impact import classify
    from taichi_sph.recipes.planet import planet_physics

    body = settled_planet(1.0, 0.3, n=600, temperature=2000.0)
    physics = planet_physics(sorted(set(body.mat.tolist())))
    sim = ts.Simulation(ts.Setup(physics=physics, particles=body.arrays(), t_end=0.0, units=PLANETARY),
                        progress=False)
    sim.integrator.start()
    p = sim.particles()
    R_true = body.meta["profile_radius"]
    by_volume = classify(p["x"], p["v"], p["m"], G=PLANETARY.G, density=p["rho"]).planet_radius
    by_fraction = classify(p["x"], p["v"], p["m"], G=PLANETARY.G).planet_radius
    msg = f"R_true {R_true:.4f}, SPH volume {by_volume:.4f}, r_90 rule {by_fraction:.4f}"
    assert by_volume == pytest.approx(R_true, rel=0.02), msg
    assert abs(by_fraction / R_true - 1) > abs(by_volume / R_true - 1), msg
