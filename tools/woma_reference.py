"""WoMa's own hydrostatic profile of the canonical ANEOS target, the reference of tests/test_tabulated_eos.py,
and a settled SPH body compared with it.

    python tools/woma_reference.py            # writes tests/data/woma_profile_aneos.npz (~40 s)
    python tools/woma_reference.py --settled RUN/snapshot_0000.hdf5   # compare a settled body with it

``--settled``: a snapshot of the settled target alone (e.g. ``taichi-sph run planet --set mass=0.887
--set core_material=ANEOS_Fe85Si15 --set mantle_material=ANEOS_forsterite``): its radius from its
particles' SPH volumes, (3/(4 pi) sum m/rho)^(1/3) (the impact analysis's planet radius), over
WoMa's, and its SPH densities against WoMa's rho(r) as the ``planet`` scene measures them against
its own profile (:func:`taichi_sph.analysis.profile.profile_errors`: ``interior`` more than 1.5 h
from the surface and the core boundary; ``smoothed`` against the profile as a kernel sum sees it).

The planet: 0.887 M_E, 30% ANEOS Fe85Si15 core, 70% ANEOS forsterite mantle, isothermal
(WoMa's ``power=0``) at 2000 K, surface pressure 1 bar; WoMa's two-layer solver
``gen_prof_L2_find_R_R1_given_M1_M2`` (Ruiz-Bonilla et al. 2021, MNRAS 500, 2861) with
its radius tolerance at 1e-6. The file holds WoMa's r (m), rho (kg/m^3), P (Pa), T (K),
the radius and core radius (m), and the inputs.
"""
import argparse
import importlib.metadata
from pathlib import Path

import numpy as np

MASS_EARTH = 0.887
CORE_FRACTION = 0.3
TEMPERATURE_K = 2000.0
SURFACE_PRESSURE = 1e5
MATERIALS = ("ANEOS_Fe85Si15", "ANEOS_forsterite")
OUT = Path(__file__).resolve().parents[1] / "tests" / "data" / "woma_profile_aneos.npz"


def woma_profile():
    import woma
    from woma.misc import glob_vars as gv

    woma.load_eos_tables(list(MATERIALS))
    M = MASS_EARTH * gv.M_earth
    planet = woma.Planet(A1_mat_layer=list(MATERIALS), A1_T_rho_type=["power=0", "power=0"], P_s=SURFACE_PRESSURE,
                         T_s=TEMPERATURE_K, A1_M_layer=np.array([CORE_FRACTION, 1 - CORE_FRACTION]) * M, num_prof=2000)
    planet.gen_prof_L2_find_R_R1_given_M1_M2(R_min=0.9 * gv.R_earth, R_max=1.05 * gv.R_earth, tol=1e-6,
                                            verbosity=0)
    return {"r": planet.A1_r, "rho": planet.A1_rho, "P": planet.A1_P, "T": planet.A1_T, "radius": planet.R,
            "core_radius": planet.A1_R_layer[0], "mass_kg": M, "core_fraction": CORE_FRACTION,
            "temperature_K": TEMPERATURE_K, "surface_pressure_Pa": SURFACE_PRESSURE, "materials": np.array(MATERIALS),
            "woma_version": importlib.metadata.version("woma")}


def compare_settled(snapshot, reference=OUT) -> dict:
    """The settled body of ``snapshot`` against WoMa's profile in ``reference`` (module docstring)."""
    from taichi_sph import backend
    from taichi_sph.analysis.profile import profile_errors
    from taichi_sph.io.snapshot import read_snapshot
    from taichi_sph.units import UnitSystem

    backend.init()
    ref = np.load(reference)
    p = read_snapshot(snapshot, units=UnitSystem("SI", 1.0, 1.0, 1.0)).particles
    x, m, rho, h = (np.asarray(p[k], float) for k in ("Coordinates", "Masses", "Densities", "SmoothingLengths"))
    order = np.argsort(ref["r"])
    errors = profile_errors(ref["r"][order], ref["rho"][order], x=x, m=m, rho=rho, h=h,
                            radius=float(ref["radius"]), core_radius=float(ref["core_radius"]))
    volume_radius = float((3.0 / (4.0 * np.pi) * np.sum(m / rho)) ** (1.0 / 3.0))
    return {"n": len(m), "volume_radius_over_woma": volume_radius / float(ref["radius"]),
            **{f"density_error_{k}": v for k, v in errors.items()}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--settled", help="compare this settled-body snapshot with the reference instead")
    args = ap.parse_args(argv)
    if args.settled:
        for key, value in compare_settled(args.settled).items():
            print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
        return
    data = woma_profile()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, **data)
    print(f"{args.out}: R = {data['radius'] / 6.371e6:.5f} R_E, R_core = {data['core_radius'] / 6.371e6:.5f} R_E")


if __name__ == "__main__":
    main()
