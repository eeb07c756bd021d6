"""Gresho-Chan vortex in 2D: a stationary, pressure-supported rotating flow.

Reference: P. M. Gresho & S. T. Chan, Int. J. Numer. Meth. Fluids 11, 621
(1990); compressible form (rho = 1, gamma = 5/3) as in Liska & Wendroff (2003)
and Springel (2010, MNRAS 401, 791); the exact (steady) solution is
:func:`taichi_sph.analysis.exact.gresho_solution` (docs/physics.md sec. 8). Units:
dimensionless; one rotation of the peak (r = 0.2, v_phi = 1) takes 2 pi 0.2 ~ 1.26.

Set-up: a square lattice of n x n equal-mass particles in the periodic unit
box [-1/2, 1/2)^2 (the vortex centred at the origin), rho = 1, v_phi and P of
the exact solution (u = P / ((gamma - 1) rho)); artificial viscosity with the
Balsara (1995) switch on by default (without it the shear is damped strongly).

Errors at every snapshot (the monitor): ``L1_v_phi`` = (1/N) sum |v_phi,i -
v_phi,exact(r_i)| over all particles (r by minimum image from the centre),
also ``L1_v_phi_vortex`` over the particles with r < 0.4 only, ``L1_v_radial``
(exact 0), ``L1_pressure`` and ``L1_density`` (exact 1).
"""
import numpy as np

import taichi_sph
from taichi_sph.analysis.exact import gresho_solution
from taichi_sph.eos.ideal_gas import IdealGas
from taichi_sph.ic.lattice import cubic_lattice
from taichi_sph.params import Param, gas_dynamics, integration, numerics, viscosity

DESCRIPTION = "Gresho-Chan vortex (2D periodic box) against the stationary exact solution"

PARAMETERS = [
    Param("n", 50, "particles per side of the unit box", low=8, high=1024, kind=int),
    Param("t_end", 1.0, "end time", low=0.0, high=10.0),
    *gas_dynamics(dim_note="2"),
    *numerics(n_snapshots=5),
]

BOX = 1.0


def setup(p):
    n, gamma = p["n"], p["gamma"]
    x = cubic_lattice(n, (-BOX / 2,) * 2, (BOX / 2,) * 2)
    dx = BOX / n
    r = np.linalg.norm(x, axis=1)
    ex = gresho_solution(r)
    e_phi = np.stack([-x[:, 1], x[:, 0]], axis=1) / np.maximum(r, 1e-300)[:, None]
    v = ex["v_phi"][:, None] * e_phi
    m = np.full(len(x), ex["rho"][0] * dx**2)
    u = ex["p"] / ((gamma - 1.0) * ex["rho"])
    eta = p["eta"]
    physics = taichi_sph.Physics(
        dim=2, eos=IdealGas(gamma), kernel=p["kernel"], eta=eta, box=(BOX, BOX), **integration(p),
        viscosity=viscosity(p))

    def error(particles, t):
        xs = particles["x"] - BOX * np.round(particles["x"] / BOX)
        rr = np.linalg.norm(xs, axis=1)
        safe = np.maximum(rr, 1e-300)
        vs = particles["v"]
        v_phi = (xs[:, 0] * vs[:, 1] - xs[:, 1] * vs[:, 0]) / safe
        v_rad = (xs[:, 0] * vs[:, 0] + xs[:, 1] * vs[:, 1]) / safe
        exact = gresho_solution(rr)
        dv = np.abs(v_phi - exact["v_phi"])
        vortex = rr < 0.4
        return {
            "L1_v_phi": float(dv.mean()),
            "L1_v_phi_vortex": float(dv[vortex].mean()),
            "L1_v_radial": float(np.abs(v_rad).mean()),
            "L1_pressure": float(np.abs(particles["P"] - exact["p"]).mean()),
            "L1_density": float(np.abs(particles["rho"] - exact["rho"]).mean()),
            "peak_v_phi": float(v_phi[vortex].max()),
        }

    return taichi_sph.Setup(physics=physics, particles={"x": x, "v": v, "m": m, "h": np.full(len(x), eta * dx), "u": u},
                            t_end=p["t_end"], n_snapshots=p["n_snapshots"], monitors={"error": error})


if __name__ == "__main__":
    taichi_sph.cli.scene_main(__file__)
