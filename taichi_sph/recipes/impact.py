"""Two settled bodies on their pre-impact orbit, and the impact's disk analysis as a run monitor.

:func:`impact_particles` places a target and an impactor (:class:`~taichi_sph.recipes.planet.Body`)
on the two-body orbit traced back from contact (:mod:`.impact_geometry`), in the
centre-of-mass frame, tagging each particle's origin (0 target, 1 impactor).
:func:`impact_monitor` classifies particles as planet, disk or escaping (Canup
2004 style, :mod:`taichi_sph.analysis.impact`) and reports the seed's outcome
metrics in lunar masses and L_EM.
"""
import math
from pathlib import Path

import numpy as np

from ..units import L_EM, PLANETARY
from ..ic.impact_geometry import add_spin, impact_initial_conditions


def impact_particles(target, impactor, *, v_contact=None, v_contact_over_vesc=None, b=None, angle_deg=None,
                     L_total=None, t_before=None, d_start=None, spin_target=None, spin_impactor=None,
                     units=PLANETARY):
    """Particle arrays of both bodies on the orbit reaching contact ``t_before`` later.

    Speeds in internal units (or ``v_contact_over_vesc``); spins as rotation periods
    (internal time units) about +z, or None. The angle is ``b``, ``angle_deg`` or
    ``L_total``: the total angular momentum about the centre of mass (internal units),
    the bodies' own rotation included, from which the orbit's share and so b follow.
    Returns (arrays, geometry).
    """
    t, i = target.centred(), impactor.centred()
    bodies = []
    for body, spin, origin in ((t, spin_target, 0), (i, spin_impactor, 1)):
        a = body.arrays(origin=origin)
        if spin:
            a["v"] = add_spin(a["x"], a["v"], period=spin)
        bodies.append(a)
    L_orbit = None
    if L_total is not None:  # |L_orbit z + S| = L_total, S the bodies' own angular momenta
        S = sum(np.sum(a["m"][:, None] * np.cross(a["x"], a["v"]), axis=0) for a in bodies)
        rest = L_total**2 - S[0] ** 2 - S[1] ** 2
        if not rest >= 0.0:
            raise ValueError(f"L_total={L_total!r}: below the bodies' own angular momentum {np.linalg.norm(S)!r}")
        L_orbit = math.sqrt(rest) - S[2]
    geo = impact_initial_conditions(t.mass, i.mass, t.radius(), i.radius(), v_contact=v_contact,
                                    v_contact_over_vesc=v_contact_over_vesc, b=b, angle_deg=angle_deg,
                                    L_orbit=L_orbit, t_before=t_before, d_start=d_start, G=units.G)
    arrays = []
    for a, pos, vel in zip(bodies, (geo.pos_target, geo.pos_impactor), (geo.vel_target, geo.vel_impactor)):
        a["x"] = a["x"] + pos
        a["v"] = a["v"] + vel
        arrays.append(a)
    merged = {k: np.concatenate([arrays[0][k], arrays[1][k]]) for k in arrays[0]}
    return merged, geo


def impact_monitor(units=PLANETARY, planet_density=None, tables=None):
    """Monitor for :class:`~taichi_sph.scene.Setup`: the impact metrics of the summary, the disk
    classified by the equivalent-circular-orbit rule (Canup 2004) and, as ``*_periapsis``, by the
    periapsis rule (orbits that never return inside the planet: the seed's "never collides with
    the Earth again"); the planet's radius from its own SPH density (``classify(density=...)``);
    with tabulated materials the disk's vapour fraction (``disk_vapour_fraction``; ``tables``: the
    table folder, default WoMa's)."""
    from ..analysis.impact import classify, disk_vapour_fraction, impact_metrics
    from ..eos.materials import material_ids

    table_ids = material_ids("ANEOS") + material_ids("SESAME")

    def monitor(particles, t):
        args = (particles["x"], particles["v"], particles["m"])
        kw = dict(G=units.G, material=particles["mat"], origin=particles["origin"], planet_density=planet_density,
                  density=particles.get("rho"),  # the planet's radius from its members' SPH volumes
                  potential=particles.get("pot"))  # the run's own potential, fresh from its diagnostics
        result = classify(*args, **kw)
        out = impact_metrics(result, units)
        peri = impact_metrics(classify(*args, criterion="periapsis", clumps=False, **kw), units)
        for key in ("disk_mass_lunar", "disk_iron_fraction", "disk_impactor_fraction", "n_disk"):
            out[f"{key}_periapsis"] = peri[key]
        if "rho" in particles and np.isin(particles["mat"], table_ids).any():
            out.update(disk_vapour_fraction(result.labels, particles["m"], particles["mat"],
                                            particles["rho"] * units.density, particles["u"] * units.specific_energy,
                                            tables=tables))
        return out

    return monitor


def impact_parameters(*, n, b, v_imp_vesc, t_end=24.0, temperature=2000.0, core_fraction=0.3, integrator="leapfrog",
                      kernel="cubic_spline", n_snapshots=24, core_material="iron", mantle_material="granite"):
    """The parameters shared by the impact scenes (defaults per scene)."""
    from ..eos.materials import names
    from ..params import Param, eos_tables, numerics

    return [
        Param("n", n, "total number of particles (equal masses)", low=200, high=5_000_000, kind=int),
        Param("b", None, f"impact parameter b = sin(impact angle) at contact (default {b:g} unless L_total is "
              "given)", low=0.0, high=0.99),
        Param("L_total", None, "total angular momentum about the centre of mass (instead of b)", unit="L_EM",
              low=0.0, high=100.0),
        Param("v_imp", None, "contact speed (default: v_imp_vesc times the mutual escape speed)", unit="km/s",
              low=0.1, high=200.0),
        Param("v_imp_vesc", v_imp_vesc, "contact speed in units of the mutual escape speed", low=0.1, high=50.0),
        Param("t_before", 1.0, "time from the start to first contact", unit="h", low=0.01, high=100.0),
        Param("t_end", t_end, "simulated time", unit="h", low=0.0, high=1000.0),
        Param("core_fraction", core_fraction, "iron core mass fraction of both bodies", low=0.0, high=0.9),
        Param("core_material", core_material, "core material", choices=tuple(names()), kind=str),
        Param("mantle_material", mantle_material, "mantle material", choices=tuple(names()), kind=str),
        eos_tables(),
        # above ~10,600 K (granite; basalt 12,300 K, dunite 18,100 K) Tillotson gives no surface where P = 0
        Param("temperature", temperature, "initial isothermal temperature (molten at 2000 K)", unit="K",
              low=1.0, high=1e4),
        Param("low_density", "tension", "Tillotson low-density treatment", choices=("tension", "floor", "cut"),
              kind=str),
        Param("h_max", 0.5, "smoothing-length cap", unit="R_earth", low=0.01, high=100.0),
        Param("seed", 0, "random seed of the particle placement (one realisation per seed)", low=0,
              high=2**31 - 1, kind=int),
        Param("numerics", "modern", "modern (the chosen kernel, grad-h, Balsara switch, the chosen integrator) or "
              "seed (Benz 1986: exponential kernel, fixed h, Monaghan-Gingold viscosity without Balsara, "
              "rkf12/pc auto at rtol = atol = 1e-5, Monaghan's Courant form; overrides kernel, integrator and "
              "courant_form)", choices=NUMERICS, kind=str),
        Param("target_ic", None, "use this relaxed target (snapshot or WoMa/SWIFT IC file)", kind=str),
        Param("impactor_ic", None, "use this relaxed impactor (snapshot or WoMa/SWIFT IC file)", kind=str),
        *numerics(integrator=integrator, kernel=kernel, n_snapshots=n_snapshots, gravity=True, timestep=None,
                  courant_form="signal_velocity"),  # SWIFT's CFL condition (docs/physics.md section 4)
    ]


#: The canonical Moon-forming impact (Canup & Asphaug 2001; Canup 2004): target and impactor masses
#: (Earth masses) and the impact parameter of a 45 degree impact.
CANONICAL_TARGET_MASS = 0.887
CANONICAL_IMPACTOR_MASS = 0.133
CANONICAL_B = math.sin(math.radians(45.0))

#: Numerics presets of the impact scenes: today's defaults, or the seed paper's (Benz 1986).
NUMERICS = ("modern", "seed")
SEED_NUMERICS = {"kernel": "exponential", "integrator": "auto", "rtol": 1e-5, "atol": 1e-5, "courant_form": "monaghan"}
# The seed's fixed h for the exponential kernel: the bodies are settled with the cubic spline (grad-h)
# and their h scaled to the exponential kernel of the same width (kernels/exponential.py: eta 0.3
# against the spline's 1.2). The grad-h equation itself has no root for the exponential kernel there.
SEED_H_SCALE = 0.3 / 1.2


def check_impact(p) -> None:
    """Constraints between an impact scene's parameters (the scenes' ``check``: refused before any body
    is settled)."""
    from ..params import ParameterError, check_eos_tables

    check_eos_tables(p)
    if p["b"] is not None and p["L_total"] is not None:
        raise ParameterError("parameters b and L_total: give one of them (b fixes the angle, L_total the angular "
                             "momentum)")
    if p["numerics"] == "seed" and p.get("timestep") == "individual":
        raise ParameterError("numerics=seed takes the seed's integrator (auto, global steps): drop "
                             "timestep=individual")
    for key in ("target_ic", "impactor_ic"):  # else the other body may be settled before the error
        if p[key] and not Path(p[key]).is_file():
            raise ParameterError(f"parameter {key}: no such file {p[key]!r} (a snapshot or a WoMa/SWIFT IC file)")


def impact_setup(p, target_mass, impactor_mass, b_default):
    """Setup of an impact scene from its resolved parameters and the two masses (Earth masses);
    ``b_default``: the impact parameter when neither b nor L_total is given."""
    from ..hydro.viscosity import Viscosity
    from ..params import integration
    from ..scene import Setup
    from ..units import R_EARTH
    from .planet import load_body, planet_physics, settled_planet

    check_impact(p)
    seed_numerics = p["numerics"] == "seed"
    if seed_numerics:
        p = {**p, **SEED_NUMERICS}
    total = target_mass + impactor_mass
    n_imp = max(100, int(round(p["n"] * impactor_mass / total)))
    bodies = []
    for mass, n, ic in ((target_mass, p["n"] - n_imp, p["target_ic"]), (impactor_mass, n_imp, p["impactor_ic"])):
        if ic:
            bodies.append(load_body(ic))
        else:
            seed = {"seed": p["seed"] + len(bodies)} if p["seed"] else {}  # seed 0: the cached default bodies
            bodies.append(settled_planet(mass, p["core_fraction"], n=n,
                                         kernel="cubic_spline" if seed_numerics else p["kernel"],
                                         core_material=p["core_material"], mantle_material=p["mantle_material"],
                                         temperature=p["temperature"], tables=p["eos_tables"], **seed))
    L_total = None if p["L_total"] is None else p["L_total"] * L_EM / PLANETARY.angular_momentum
    b = b_default if p["b"] is None and L_total is None else p["b"]
    v_contact = p["v_imp"] * 1e3 / PLANETARY.velocity if p["v_imp"] else None
    arrays, geo = impact_particles(*bodies, v_contact=v_contact,
                                   v_contact_over_vesc=None if v_contact else p["v_imp_vesc"],
                                   b=b, L_total=L_total, t_before=p["t_before"])
    if seed_numerics:
        arrays["h"] = arrays["h"] * SEED_H_SCALE
    materials = sorted(set(arrays["mat"].tolist()))
    seed_choices = {"viscosity": Viscosity(balsara=False), "fixed_h": True} if seed_numerics else {}
    physics = planet_physics(materials, kernel=p["kernel"], low_density=p["low_density"], tables=p["eos_tables"],
                             **integration(p), h_max=p["h_max"] * R_EARTH / PLANETARY.length_m, **seed_choices)
    notes = {"geometry": geo.summary(),
             "target": {k: v for k, v in bodies[0].meta.items() if k != "profile"},
             "impactor": {k: v for k, v in bodies[1].meta.items() if k != "profile"}}
    if seed_numerics:  # what ran, where the preset overrode the parameters recorded in run.json
        notes["numerics_seed"] = {**SEED_NUMERICS, "viscosity_balsara": False, "fixed_h": True}
    return Setup(physics=physics, particles=arrays, t_end=p["t_end"], units=PLANETARY,
                 n_snapshots=p["n_snapshots"], monitors={"impact": impact_monitor(tables=p["eos_tables"])},
                 notes=notes)
