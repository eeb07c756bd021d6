"""Run a SWIFT/WoMa-format initial-condition file as it is.

The file's ``PartType0`` datasets (Coordinates, Velocities, Masses,
InternalEnergies, SmoothingLength(s), MaterialIDs, optionally Densities and
Origins) are read in their own units (the ``Units`` group, cgs factors) and
converted to the planetary internal units (M_earth, R_earth, hour). Each particle's
EOS is its MaterialID's, with self-gravity: Tillotson (SWIFT ids 100 iron, 101 granite,
102 water, 103 basalt, 104 ice), SESAME 300-302 and ANEOS 400-402 tables; an id of an
EOS family not implemented here (HM80 2xx, other SESAME-type tables) is refused by name. A snapshot written
by this code is also a valid input (resume a finished run past its end, or
re-run a relaxed body). The impact analysis (planet / disk / escaping) is
reported at every snapshot.
"""
import numpy as np

import taichi_sph
from taichi_sph.eos.materials import check_implemented
from taichi_sph.recipes.impact import impact_monitor
from taichi_sph.recipes.planet import load_body, planet_physics
from taichi_sph.params import Param, ParameterError, check_eos_tables, eos_tables, integration, numerics
from taichi_sph.units import PLANETARY, R_EARTH

DESCRIPTION = "run any SWIFT/WoMa-format HDF5 initial-condition file (Tillotson/ANEOS/SESAME + self-gravity)"

PARAMETERS = [
    Param("ic", "", "path to the HDF5 initial-condition file (required)", kind=str),
    Param("t_end", 1.0, "simulated time", unit="h", low=0.0, high=1000.0),
    Param("low_density", "tension", "Tillotson low-density treatment", choices=("tension", "floor", "cut"), kind=str),
    eos_tables(),
    Param("h_max", 0.5, "smoothing-length cap", unit="R_earth", low=0.01, high=100.0),
    *numerics(n_snapshots=10, gravity=True, timestep=None, courant_form="signal_velocity"),  # SWIFT's CFL condition
]


def check(p):
    """Constraints between the parameters, before anything is built."""
    if not p["ic"]:
        raise ParameterError("parameter ic is required: --set ic=PATH (a SWIFT/WoMa HDF5 file)")
    check_eos_tables(p)


def setup(p):
    body = load_body(p["ic"], units=PLANETARY)
    check_implemented(body.mat, p["ic"])
    arrays = body.arrays()
    origins = body.meta.get("origins")
    arrays["origin"] = origins if origins is not None else np.zeros(body.n, dtype=np.int32)
    physics = planet_physics(sorted(set(body.mat.tolist())), kernel=p["kernel"], low_density=p["low_density"],
                             tables=p["eos_tables"],
                             **integration(p), h_max=p["h_max"] * R_EARTH / PLANETARY.length_m)
    return taichi_sph.Setup(physics=physics, particles=arrays, t_end=p["t_end"], units=PLANETARY,
                            n_snapshots=p["n_snapshots"], monitors={"impact": impact_monitor(tables=p["eos_tables"])},
                            notes={"ic": p["ic"], "n_materials": len(set(body.mat.tolist()))})


if __name__ == "__main__":
    taichi_sph.cli.scene_main(__file__)
