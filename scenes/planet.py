"""One differentiated planet, built from its hydrostatic profile, settled, then left alone.

The hydrostatic profile (Tillotson or tabulated EOS, iron core + rock mantle, isothermal or
uniform u) gives equal-mass particles on near-equal-area shells; damped SPH +
self-gravity settles them at the profile's temperature (rms speed < 1% of the
escape speed); the scene then evolves the settled planet for ``t_end`` with no
damping and measures how well it stays in equilibrium. Metrics: rms speed over the
escape speed, and the mean relative deviation of the SPH density from the
hydrostatic profile (taichi_sph/analysis/profile.py): ``profile_error_interior``
against the profile itself away from the surface and core boundary (the
equilibrium's measure), ``profile_error_smoothed`` against the profile as an SPH
kernel sum sees it (the placement's measure), ``profile_error_all`` over all
particles (dominated by the surface and core-boundary layers).
"""
import numpy as np

import taichi_sph
from taichi_sph.analysis.profile import profile_errors
from taichi_sph.eos.materials import names as material_names
from taichi_sph.recipes.planet import escape_speed, planet_physics, settled_planet
from taichi_sph.params import Param, check_eos_tables, eos_tables, integration, numerics
from taichi_sph.units import PLANETARY

DESCRIPTION = "build, settle and evolve one differentiated planet (Tillotson or ANEOS/SESAME, self-gravity)"

PARAMETERS = [
    Param("mass", 1.0, "planet mass", unit="M_earth", low=0.001, high=20.0),
    Param("core_fraction", 0.3, "core mass fraction", low=0.0, high=0.9),
    Param("core_material", "iron", "core material", choices=tuple(material_names()), kind=str),
    Param("mantle_material", "granite", "mantle material", choices=tuple(material_names()), kind=str),
    Param("temperature", 2000.0, "isothermal temperature (unless specific_energy is set)", unit="K", low=1.0, high=1e5),
    Param("specific_energy", None, "uniform specific internal energy instead of a temperature", unit="J/kg",
          low=1.0, high=1e9),
    Param("n", 2000, "number of particles", low=100, high=2_000_000, kind=int),
    eos_tables(),
    Param("t_end", 5.0, "time evolved after settling", unit="h", low=0.0, high=1000.0),
    *numerics(n_snapshots=5, gravity=True),
]


def planet(p):
    """The settled planet of parameters ``p`` (from the cache after the first time)."""
    thermal = {"specific_energy": p["specific_energy"]} if p["specific_energy"] else {"temperature": p["temperature"]}
    return settled_planet(p["mass"], p["core_fraction"], n=p["n"], kernel=p["kernel"],
                          core_material=p["core_material"], mantle_material=p["mantle_material"],
                          tables=p["eos_tables"], **thermal)


check = check_eos_tables  # before anything is built


def setup(p):
    body = planet(p)
    v_esc = escape_speed(body.mass, body.meta["profile_radius"], PLANETARY.G)
    prof = body.meta["profile"]

    def error(particles, t):
        m, v = particles["m"], particles["v"]
        rms = float(np.sqrt(np.sum(m * np.sum(v * v, 1)) / m.sum()))
        err = profile_errors(prof["r"], prof["rho"], x=particles["x"], m=m, rho=particles["rho"],
                             h=particles["h"], radius=body.meta["profile_radius"],
                             core_radius=body.meta["core_radius"], kernel=p["kernel"])
        return {"rms_speed_over_vesc": rms / v_esc, **{f"profile_error_{k}": e for k, e in err.items()}}

    physics = planet_physics(sorted(set(body.mat.tolist())), kernel=p["kernel"], tables=p["eos_tables"],
                             **integration(p))
    return taichi_sph.Setup(physics=physics, particles=body.arrays(), t_end=p["t_end"], units=PLANETARY,
                            n_snapshots=p["n_snapshots"], monitors={"error": error},
                            notes={"settle": {k: body.meta.get(k) for k in ("settle_rounds", "settle_rms_over_vesc")}})


if __name__ == "__main__":
    taichi_sph.cli.scene_main(__file__)
