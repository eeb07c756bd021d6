"""Draw a settled planet's SPH densities against its hydrostatic profile, after it has evolved freely.

For each N: the ``planet`` scene (build, settle, then ``t_end`` hours with no damping);
the particles' densities against radius (iron and granite coloured), the hydrostatic
profile they were placed from, and that profile as an SPH kernel sum of particles
placed on it sees it (taichi_sph/analysis/profile.py: rho_W at each particle's
radius and h; settled particles sit on the profile itself away from the layers). The
title of each panel gives the scene's profile errors at the end.
Usage: ``python tools/plot_planet_profile.py [--n 600 2000] [--t-end 5] [--out docs/images/planet_profile.png]``.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", nargs="+", type=int, default=[600, 2000])
    ap.add_argument("--t-end", type=float, default=5.0, help="hours of free evolution after settling")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "images" / "planet_profile.png")
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import taichi_sph as ts
    from taichi_sph.analysis.profile import smoothed_profile_density
    from taichi_sph.io.atomic import atomic_path
    from taichi_sph.scene import load_scene

    ts.backend.init()
    scene = load_scene("planet")

    fig, axes = plt.subplots(1, len(args.n), figsize=(5.2 * len(args.n), 4.2), squeeze=False)
    for ax, n in zip(axes[0], args.n):
        params = scene.resolve({"n": n, "t_end": args.t_end, "n_snapshots": 1})
        prof = scene.module.planet(params).meta["profile"]
        sim = ts.Simulation(scene.setup(params), name="planet", parameters=params, progress=False)
        summary = sim.run()
        p = sim.particles()
        r = np.linalg.norm(p["x"] - (p["m"][:, None] * p["x"]).sum(0) / p["m"].sum(), axis=1)
        order = np.argsort(r)
        rho_w = smoothed_profile_density(prof["r"], prof["rho"], r[order], p["h"][order])
        iron = p["mat"] == 100
        ax.scatter(r[iron], p["rho"][iron], s=4, c="tab:red", label="SPH, iron")
        ax.scatter(r[~iron], p["rho"][~iron], s=4, c="tab:olive", label="SPH, granite")
        ax.plot(prof["r"], prof["rho"], "k-", lw=1.2, label="hydrostatic profile")
        ax.plot(r[order], rho_w, "b-", lw=0.8, alpha=0.7, label="profile as an SPH sum of placed particles sees it")
        err = summary["error"]
        ax.set_title(f"N = {n}, t = {args.t_end:g} h after settling\nerror: {100 * err['profile_error_interior']:.2f}% "
                     f"(interior), {100 * err['profile_error_smoothed']:.1f}% (against the smoothed profile); "
                     f"rms v = {100 * err['rms_speed_over_vesc']:.2f}% v_esc", fontsize=8)
        ax.set_xlabel("r [R_E]")
        ax.set_ylabel("density [M_E / R_E^3]")
        ax.legend(fontsize=7)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    print(f"figure: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
