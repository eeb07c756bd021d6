"""Evrard (1988) collapse: an initially cold, self-gravitating gas sphere falls in and bounces.

Reference: A. E. Evrard, MNRAS 235, 911 (1988); also Hernquist & Katz
(1989, ApJS 70, 419) and Springel (2005, MNRAS 364, 1105), docs/physics.md
sec. 8. Units: dimensionless, G = M = R = 1; time in units of sqrt(R^3 / (G M))
(the collapse and bounce happen around t ~ 1; the usual plots run to t = 3).

Set-up: gamma = 5/3, rho(r) = M / (2 pi R^2 r) for r < R, u = 0.05 G M / R,
at rest. The particles are a cubic lattice of n points across the diameter
cut to the unit ball and stretched radially, r' = r^(3/2) (a uniform mass
distribution has M(<r) = r^3, the target M(<r') = r'^2); equal masses M/N.
Self-gravity by direct summation with cubic-spline softening at the SPH
smoothing length (``Physics(gravity_softening="cubic_spline", G=1)``).

Metrics at every snapshot (the ``error`` monitor): the kinetic, thermal,
potential and total energy, the relative total-energy error |E - E(0)| / |E(0)|
(exact: 0; E = W0 + 0.05 = -0.61667 for the continuum sphere), the initial
potential energy against W0 = -(2/3) G M^2 / R, and the peak density. No exact
solution exists; the energy curves are for comparison with the published
curves (Evrard 1988; Hernquist & Katz 1989; Springel 2005) and with
higher-resolution runs of this scene; no reference numbers are built in
(none were transcribed from those papers).
"""
import numpy as np

import taichi_sph
from taichi_sph.eos.ideal_gas import IdealGas
from taichi_sph.ic.lattice import cubic_lattice
from taichi_sph.params import Param, gas_dynamics, integration, numerics, viscosity

DESCRIPTION = "Evrard adiabatic collapse of a self-gravitating gas sphere (energy curves, conservation)"

PARAMETERS = [
    Param("n", 20, "lattice points across the diameter before stretching (N ~ 0.52 n^3)", low=6, high=100, kind=int),
    Param("t_end", 0.8, "end time in units of sqrt(R^3/(G M)) (the literature plots go to 3)", low=0.0, high=3.0),
    Param("u0", 0.05, "initial specific internal energy in G M / R", low=0.0, high=10.0),
    *gas_dynamics(dim_note="3"),
    *numerics(n_snapshots=8, gravity=True),
]

G = 1.0
MASS = 1.0
RADIUS = 1.0
W0 = -2.0 / 3.0 * G * MASS**2 / RADIUS


def evrard_particles(n):
    """Positions (N, 3) of the stretched lattice: density M / (2 pi R^2 r) inside R."""
    x = cubic_lattice(n, (-1.0,) * 3, (1.0,) * 3)
    r = np.linalg.norm(x, axis=1)
    x, r = x[r < 1.0], r[r < 1.0]
    return RADIUS * x * np.sqrt(r)[:, None]  # |x'| = r^(3/2)


def setup(p):
    x = evrard_particles(p["n"])
    n_part = len(x)
    m = np.full(n_part, MASS / n_part)
    r = np.linalg.norm(x, axis=1)
    rho = MASS / (2.0 * np.pi * RADIUS**2 * r)
    eta = p["eta"]
    h = eta * (m / rho) ** (1.0 / 3.0)
    u = np.full(n_part, p["u0"] * G * MASS / RADIUS)
    physics = taichi_sph.Physics(
        dim=3, eos=IdealGas(p["gamma"]), kernel=p["kernel"], eta=eta, **integration(p),
        gravity_softening="cubic_spline", G=G,
        viscosity=viscosity(p))
    first = {}

    def error(particles, t):
        mm = particles["m"]
        ekin = 0.5 * float(np.sum(mm * np.sum(particles["v"] ** 2, axis=1)))
        eth = float(np.sum(mm * particles["u"]))
        epot = 0.5 * float(np.sum(mm * particles["pot"]))
        etot = ekin + eth + epot
        first.setdefault("E", etot)
        first.setdefault("W", epot)
        return {
            "kinetic_energy": ekin,
            "thermal_energy": eth,
            "potential_energy": epot,
            "total_energy": etot,
            "energy_rel_error": abs(etot - first["E"]) / abs(first["E"]),
            "initial_potential_energy": first["W"],
            "initial_potential_rel_error": abs(first["W"] - W0) / abs(W0),
            "max_density": float(np.max(particles["rho"])),
        }

    return taichi_sph.Setup(physics=physics, particles={"x": x, "v": np.zeros_like(x), "m": m, "h": h, "u": u},
                            t_end=p["t_end"], n_snapshots=p["n_snapshots"], monitors={"error": error},
                            notes={"W0_continuum": W0, "E_total_continuum": W0 + p["u0"]})


if __name__ == "__main__":
    taichi_sph.cli.scene_main(__file__)
