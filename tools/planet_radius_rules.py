"""How much an impact's disk depends on the ruler for the planet's radius.

    python tools/planet_radius_rules.py RUN/snapshot_0024.hdf5 [MORE.hdf5 ...]

For each snapshot (an impact scene's, SWIFT layout) the planet, disk and escaping matter are
classified (:func:`taichi_sph.analysis.impact.classify`, both disk rules) with the planet's radius
R_p from three rulers:

* ``sph``: the members' SPH volumes m_i / rho_i with the run's own densities (what the runs'
  summaries use);
* ``r90``: the radius enclosing 90% of the members' mass, times 0.9^(-1/3) (``density=None``);
* ``nn32``: the members' volumes from a kernel-free density, rho_i = 32 m_i / (4/3 pi r_32,i^3)
  with r_32,i the distance to the 32nd nearest particle (Loftsgaarden & Quesenberry 1965), which
  depends on the positions alone, not on the run's kernel or smoothing lengths.

Prints one markdown row per snapshot and ruler: R_p (R_E), the planet's mass (M_E), the disk by the
equivalent-circular-orbit and periapsis rules (lunar masses) and the a_eq disk's iron fraction.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

NEIGHBOURS = 32


def nearest_neighbour_density(pos: np.ndarray, mass: np.ndarray, k: int = NEIGHBOURS) -> np.ndarray:
    """rho_i = k m_i / (4/3 pi r_k,i^3), r_k,i the distance from particle i to its k-th nearest other."""
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(pos).query(pos, k=k + 1)  # the first hit is the particle itself
    return k * mass / (4.0 / 3.0 * np.pi * dist[:, k] ** 3)


def rulers(particles: dict) -> dict:
    """``classify`` keyword for each ruler: name -> {"density": array or None}."""
    x, m = particles["Coordinates"], particles["Masses"]
    return {"sph": {"density": particles["Densities"]}, "r90": {"density": None},
            "nn32": {"density": nearest_neighbour_density(x, m)}}


def measure(particles: dict, units) -> dict:
    """ruler -> {planet_radius_earth, planet_mass_earth, disk_mass_lunar, disk_mass_lunar_periapsis,
    disk_iron_fraction} for one snapshot's particles (in ``units``)."""
    from taichi_sph.analysis.impact import classify, impact_metrics

    p = particles
    base = dict(G=units.G, material=p.get("MaterialIDs"), origin=p.get("Origins"), potential=p.get("Potentials"),
                clumps=False)
    out = {}
    for name, kw in rulers(p).items():
        a_eq = impact_metrics(classify(p["Coordinates"], p["Velocities"], p["Masses"], **base, **kw), units)
        peri = impact_metrics(classify(p["Coordinates"], p["Velocities"], p["Masses"], criterion="periapsis",
                                       **base, **kw), units)
        out[name] = {k: a_eq[k] for k in ("planet_radius_earth", "planet_mass_earth", "disk_mass_lunar",
                                          "disk_iron_fraction")}
        out[name]["disk_mass_lunar_periapsis"] = peri["disk_mass_lunar"]
    return out


def _f(x, fmt="{:.2f}"):
    return "-" if x is None or not np.isfinite(x) else fmt.format(x)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="planet_radius_rules.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("snapshots", nargs="+", type=Path)
    args = ap.parse_args(argv)
    missing = [str(s) for s in args.snapshots if not s.is_file()]
    if missing:
        print(f"planet_radius_rules: error: snapshots: no such file: {', '.join(missing)}", file=sys.stderr)
        return 2
    from taichi_sph.io.snapshot import read_snapshot
    from taichi_sph.units import PLANETARY

    print("| snapshot | ruler | R_p (R_E) | planet (M_E) | disk, a_eq rule | disk, periapsis rule | iron fraction |")
    print("|---|---|---|---|---|---|---|")
    for path in args.snapshots:
        try:
            particles = read_snapshot(path, PLANETARY).particles
        except ValueError as exc:
            print(f"planet_radius_rules: error: {exc}", file=sys.stderr)
            return 2
        for name, r in measure(particles, PLANETARY).items():
            print(f"| {path} | {name} | {_f(r['planet_radius_earth'], '{:.3f}')} | {_f(r['planet_mass_earth'], '{:.3f}')} | "
                  f"{_f(r['disk_mass_lunar'])} | {_f(r['disk_mass_lunar_periapsis'])} | {_f(r['disk_iron_fraction'])} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
