"""The outcome of an impact snapshot in the measures used to compare codes on the same IC.

For a snapshot (ours or SWIFT's) prints: the bound mass of the largest remnant (planet plus the
matter bound to it, M_E; Canup 2004 classification, taichi_sph.analysis.impact), the planet's own
mass, the mass fraction farther than 2 R_E from the remnant's centre of mass, the bound fraction of
the granite (Tillotson 101), and the maximum density (kg/m^3).

Usage: ``python tools/remnant_report.py runs/race/snapshot_0010.hdf5``
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from taichi_sph.analysis.impact import ESCAPING, classify  # noqa: E402
from taichi_sph.io.snapshot import read_snapshot  # noqa: E402
from taichi_sph.units import M_EARTH, PLANETARY, R_EARTH  # noqa: E402


def remnant_report(path) -> dict:
    snap = read_snapshot(path, units=PLANETARY)
    p = snap.particles
    x, v, m = p["Coordinates"], p["Velocities"], p["Masses"]
    mat = np.asarray(p["MaterialIDs"])
    res = classify(x, v, m, G=PLANETARY.G, material=mat, density=p.get("Densities"))
    bound = res.labels != ESCAPING
    far = np.linalg.norm(x - res.planet_position, axis=1) > 2.0 * R_EARTH / PLANETARY.length_m
    granite = mat == 101
    to_me = PLANETARY.mass_kg / M_EARTH
    return {
        "snapshot": str(path), "time_s": snap.time * PLANETARY.time_s, "n": int(len(m)),
        "bound_mass_largest_remnant_M_E": float(m[bound].sum() * to_me),
        "planet_mass_M_E": float(res.planet_mass * to_me),
        "mass_fraction_beyond_2R_E": float(m[far].sum() / m.sum()),
        "granite_bound_fraction": float(m[granite & bound].sum() / m[granite].sum()) if granite.any() else None,
        "max_density_kg_m3": float(np.max(p["Densities"]) * PLANETARY.density) if "Densities" in p else None,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("snapshot", type=Path)
    print(json.dumps(remnant_report(ap.parse_args(argv).snapshot), indent=1))


if __name__ == "__main__":
    main()
