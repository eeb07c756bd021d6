#!/usr/bin/env python
"""Plot the pressure P(rho, u) of one material: Tillotson with its three regimes marked, or a table.

Usage::

    python tools/plot_eos.py granite granite_eos.png [--low-density tension|floor|cut]
                             [--eta-max 3] [--eta-min 0.05]
    python tools/plot_eos.py ANEOS_forsterite forsterite_eos.png [--eos-tables DIR]

A table (SESAME/ANEOS): left, P over (rho, u) on a log colour scale with the
liquid-vapour dome (where the table has one) drawn; right, isotherms P(rho) through
the dome.

Left: P over (rho/rho0, u), signed logarithmic colour scale (Pa), the compressed/cold
region (rho >= rho0, or u < E_iv), the hybrid band (rho < rho0, E_iv <= u <= E_cv,
hatched) and the hot expanded region (rho < rho0, u > E_cv) outlined; the cold curve
u_cold(rho) dashed.  Right: isoenergetic curves P(rho) at a few u.  Pressures come from
:func:`taichi_sph.eos.evaluate`, i.e. the simulation's own ``ti.func``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _save(fig, path) -> Path:
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_eos(material_name, path, low_density: str = "tension", eta_min: float = 0.05,
             eta_max: float = 3.0, n: int = 240) -> Path:
    """Write the figure to ``path`` (PNG) and return the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import SymLogNorm

    from taichi_sph import backend
    from taichi_sph.eos import cold_energy, evaluate, material

    if not 0 < eta_min < 1 < eta_max:
        raise ValueError(f"eta_min={eta_min}, eta_max={eta_max}: need 0 < eta_min < 1 < eta_max")
    backend.init()
    m = material(material_name)
    eta = np.geomspace(eta_min, eta_max, n)
    u = np.geomspace(1e-3 * m.E_iv, 30.0 * m.E_cv, n)
    E, U = np.meshgrid(eta, u)
    P, _ = evaluate(m, E * m.rho0, U, low_density=low_density)

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 5.2), constrained_layout=True)
    lin = 10.0 ** np.round(np.log10(max(1e5, 1e-4 * m.A)))  # a decade: clean ticks
    pm = ax.pcolormesh(E, U, P, shading="auto", cmap="RdBu_r",
                       norm=SymLogNorm(linthresh=lin, vmin=-np.abs(P).max(), vmax=np.abs(P).max()))
    fig.colorbar(pm, ax=ax, label="P (Pa), symmetric log scale")
    ax.contour(E, U, P, levels=[0.0], colors="k", linewidths=1.2)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.axvline(1.0, color="k", lw=1.5)
    ax.hlines([m.E_iv, m.E_cv], eta_min, 1.0, colors="k", lw=1.5)
    ax.fill_between([eta_min, 1.0], m.E_iv, m.E_cv, facecolor="none", edgecolor="0.2",
                    hatch="//", lw=0.0)
    eta_c = np.geomspace(1.0, eta_max, 100)
    ax.plot(eta_c, np.maximum(cold_energy(m, eta_c * m.rho0), u[0]), "k--", lw=1,
            label="cold curve u_cold")
    ax.text(1.05 * eta_min, np.sqrt(m.E_iv * u[0]), "cold expanded\n(P_c)", fontsize=9)
    ax.text(1.05 * eta_min, np.sqrt(m.E_iv * m.E_cv), "hybrid\n(interpolated)", fontsize=9)
    ax.text(1.05 * eta_min, 3.0 * m.E_cv, "hot expanded (P_e)", fontsize=9)
    ax.text(1.1, np.sqrt(m.E_iv * u[0]), "compressed (P_c)", fontsize=9)
    ax.set_xlabel("rho / rho0")
    ax.set_ylabel("u (J/kg)")
    ax.set_title(f"Tillotson {m.name} (id {m.mat_id}), low_density={low_density}; "
                 "black: P = 0", fontsize=10)
    ax.legend(loc="lower right", fontsize=8)

    for uu, lab in [(0.0, "u = 0"), (0.5 * m.E_iv, "u = E_iv/2"),
                    (0.5 * (m.E_iv + m.E_cv), "u = (E_iv+E_cv)/2"), (2.0 * m.E_cv, "u = 2 E_cv")]:
        Pr, _ = evaluate(m, eta * m.rho0, np.full_like(eta, uu), low_density=low_density)
        ax2.plot(eta, Pr, label=lab)
    ax2.set_xscale("log")
    ax2.set_yscale("symlog", linthresh=lin)
    ax2.axvline(1.0, color="k", lw=0.8)
    ax2.axhline(0.0, color="k", lw=0.8)
    ax2.set_xlabel("rho / rho0")
    ax2.set_ylabel("P (Pa)")
    ax2.set_title("isoenergetic P(rho)", fontsize=10)
    ax2.legend(fontsize=8)
    return _save(fig, path)


def plot_table(material_name, path, tables: str | None = None, n: int = 240) -> Path:
    """Write the figure of a tabulated material to ``path`` (PNG) and return the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    from taichi_sph import backend
    from taichi_sph.eos import energy_from_temperature, evaluate, host_table, material

    backend.init()
    m = material(material_name)
    t = host_table(m, tables).tables[0]
    rho = np.geomspace(max(t.rho[0], 1e-3), t.rho[-1], n)
    u = np.geomspace(max(t.u.min(), 1e3), t.u.max(), n)
    R, U = np.meshgrid(rho, u)
    P, _ = evaluate(m, R, U, tables=tables)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 5.2), constrained_layout=True)
    pm = ax.pcolormesh(R, U, np.maximum(P, 1.0), shading="auto", cmap="viridis", norm=LogNorm(vmin=1.0))
    fig.colorbar(pm, ax=ax, label="P (Pa)")
    dome = t.dome
    if dome is not None:
        for key, style in (("rho_l", "r-"), ("rho_v", "r-")):
            ax.plot(dome[key], energy_from_temperature(m, dome[key], dome["T"], tables=tables), style, lw=1.2)
        ax.plot([], [], "r-", label=f"liquid-vapour dome (T_crit {dome['T_crit']:.0f} K)")
    ax.set(xscale="log", yscale="log", xlabel="rho (kg/m^3)", ylabel="u (J/kg)",
           xlim=(rho[0], rho[-1]), ylim=(u[0], u[-1]))
    ax.set_title(f"{m.family} table {m.name} (id {m.mat_id}): {Path(t.path).name}", fontsize=10)
    ax.legend(loc="lower right", fontsize=8)
    for T in (300.0, 2000.0, 5000.0, 2e4):
        rr = np.geomspace(max(t.rho[0], 1e-3), t.rho[-1], 400)
        Pr, _ = evaluate(m, rr, energy_from_temperature(m, rr, np.full_like(rr, T), tables=tables), tables=tables)
        ax2.plot(rr, np.maximum(Pr, 1e-3), label=f"T = {T:g} K")
    ax2.set(xscale="log", yscale="log", xlabel="rho (kg/m^3)", ylabel="P (Pa)")
    ax2.set_title("isotherms P(rho) (flat across the dome)", fontsize=10)
    ax2.legend(fontsize=8)
    return _save(fig, path)


def main(argv=None) -> int:
    from taichi_sph.eos import names

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    ap.add_argument("material", help=f"material name or id ({', '.join(names())})")
    ap.add_argument("output", help="PNG path")
    ap.add_argument("--low-density", default="tension", choices=("tension", "floor", "cut"))
    ap.add_argument("--eta-min", type=float, default=0.05)
    ap.add_argument("--eta-max", type=float, default=3.0)
    ap.add_argument("--eos-tables", default=None, help="folder of the SESAME/ANEOS tables (default: WoMa's)")
    args = ap.parse_args(argv)
    from taichi_sph.eos import TableMaterial, material

    if isinstance(material(args.material), TableMaterial):
        out = plot_table(args.material, args.output, args.eos_tables)
    else:
        out = plot_eos(args.material, args.output, args.low_density, args.eta_min, args.eta_max)
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
