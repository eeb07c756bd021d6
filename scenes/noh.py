"""Noh (1987) implosion: cold gas streaming radially inwards, checked against the exact solution.

Reference: W. F. Noh, J. Comput. Phys. 72, 78 (1987); the exact solution is
:func:`taichi_sph.analysis.exact.noh_solution` (docs/physics.md sec. 8). Units:
dimensionless (rho0 = 1, v0 = 1).

Set-up: particles on a cubic (dim = 3, default) or square (dim = 2) lattice of
spacing 2/n inside the ball |x| < 1, rho0 = 1, v = -r_hat, u = u0 (tiny: P ~ 0),
gamma = 5/3; no boundary: the outer surface is free. Since the gas is cold it
moves ballistically, and the free surface (at r = 1 - t) disturbs only the
densities within a kernel support of it, so the measured region r < R_measure
= 0.75 (1 - t_end) sees the exact pre-shock inflow up to t_end (the default
t_end = 0.6 puts the shock at r_s = t/3 = 0.2, the surface at 0.4).

Errors at each snapshot (t > 0):

* ``L1_density``: (1/N) sum |rho_i - rho_exact(r_i)| over the particles with r < R_measure;
* ``post_shock_density``: the median density of the particles with
  0.3 r_s < r < 0.8 r_s (exact ((gamma+1)/(gamma-1))^dim: 64 in 3D, 16 in 2D),
  and its relative error;
* ``shock_radius``: the innermost radius where the binned radial velocity falls
  below -v0/2 (half-way between the post-shock rest and the inflow; robust also
  when the post-shock density is far too low), against r_s = (gamma - 1) t / 2;
* wall heating (Noh 1987): ``central_density`` is the mean
  density of the particles with r < 0.15 r_s, reported as the fraction of the
  exact post-shock value (``central_density_ratio``; < 1 is the dip caused by
  the excess entropy that the artificial viscosity deposits at the origin),
  and ``central_u_ratio`` the mean specific internal energy there over the
  exact v0^2/2.
"""
import numpy as np

import taichi_sph
from taichi_sph.analysis.exact import noh_shock_radius, noh_solution
from taichi_sph.eos.ideal_gas import IdealGas
from taichi_sph.ic.lattice import cubic_lattice
from taichi_sph.params import Param, gas_dynamics, integration, numerics, viscosity

DESCRIPTION = "Noh implosion (3D sphere or 2D disc, free surface) against the exact solution"

PARAMETERS = [
    Param("dim", 3, "dimension", choices=(2, 3), kind=int),
    Param("n", 30, "particles across the diameter (lattice spacing 2/n)", low=8, high=400, kind=int),
    Param("t_end", 0.6, "end time (shock at t/3 for gamma 5/3; r_s < R_measure needs t < 0.69)", low=0.0, high=0.65),
    Param("u0", 1e-6, "initial specific internal energy (P ~ 0)", low=0.0, high=1e-2),
    *gas_dynamics(),
    *numerics(n_snapshots=6),
]

RADIUS = 1.0
RHO0 = 1.0
V0 = 1.0


def measure_radius(t):
    """Outer edge of the measured region: 3/4 of the way to the free surface at r = 1 - t."""
    return 0.75 * (RADIUS - V0 * t)


def binned_profile(r, q, width, r_max):
    edges = np.arange(0.0, r_max + width, width)
    idx = np.digitize(r, edges) - 1
    ok = (idx >= 0) & (idx < len(edges) - 1)
    counts = np.bincount(idx[ok], minlength=len(edges) - 1)
    sums = np.bincount(idx[ok], weights=q[ok], minlength=len(edges) - 1)
    keep = counts > 0
    return (0.5 * (edges[:-1] + edges[1:]))[keep], sums[keep] / counts[keep]


def shock_radius_from_velocity(r_bins, v_bins, level):
    """Innermost radius where the binned velocity drops through ``level`` (linear between bins); 0 if never."""
    below = np.flatnonzero(v_bins < level)
    if len(below) == 0:
        return 0.0
    k = int(below[0])
    if k == 0:
        return float(r_bins[0])
    f = (v_bins[k - 1] - level) / (v_bins[k - 1] - v_bins[k])
    return float(r_bins[k - 1] + f * (r_bins[k] - r_bins[k - 1]))


def setup(p):
    dim, n, gamma = p["dim"], p["n"], p["gamma"]
    dx = 2.0 * RADIUS / n
    x = cubic_lattice(n, (-RADIUS,) * dim, (RADIUS,) * dim)
    r = np.linalg.norm(x, axis=1)
    x = x[r < RADIUS]
    r = r[r < RADIUS]
    v = -V0 * x / r[:, None]
    m = np.full(len(x), RHO0 * dx**dim)
    eta = p["eta"]
    h = np.full(len(x), eta * dx)
    u = np.full(len(x), p["u0"])
    physics = taichi_sph.Physics(
        dim=dim, eos=IdealGas(gamma), kernel=p["kernel"], eta=eta, **integration(p),
        viscosity=viscosity(p))
    compression = (gamma + 1.0) / (gamma - 1.0)
    rho_post = RHO0 * compression**dim
    u_post = 0.5 * V0**2

    def error(particles, t):
        if t <= 0:
            return {}
        rr = np.linalg.norm(particles["x"], axis=1)
        rho = particles["rho"]
        r_meas = measure_radius(t)
        r_s = float(noh_shock_radius(t, gamma, V0))
        inside = rr < r_meas
        exact = noh_solution(rr[inside], t, gamma=gamma, dim=dim, rho0=RHO0, v0=V0)
        v_rad = np.sum(particles["v"] * particles["x"], axis=1) / np.maximum(rr, 1e-300)
        post = (rr > 0.3 * r_s) & (rr < 0.8 * r_s)
        rho_med = float(np.median(rho[post])) if np.any(post) else float("nan")
        centre = rr < 0.15 * r_s
        if not np.any(centre):  # fewer than one particle there: take the innermost few
            centre = rr <= np.sort(rr)[min(len(rr) - 1, 2 ** dim)]
        r_bins, v_bins = binned_profile(rr[inside], v_rad[inside], 0.5 * dx / compression, r_meas)
        r_shock = shock_radius_from_velocity(r_bins, v_bins, -0.5 * V0)
        return {
            "L1_density": float(np.abs(rho[inside] - exact["rho"]).mean()),
            "L1_velocity": float(np.abs(v_rad[inside] - exact["v"]).mean()),
            "post_shock_density": rho_med,
            "post_shock_density_exact": rho_post,
            "post_shock_density_rel_error": abs(rho_med - rho_post) / rho_post,
            "shock_radius": r_shock,
            "shock_radius_exact": r_s,
            "shock_radius_rel_error": abs(r_shock - r_s) / r_s,
            "central_density": float(rho[centre].mean()),
            "central_density_ratio": float(rho[centre].mean() / rho_post),
            "central_u_ratio": float(particles["u"][centre].mean() / u_post),
            "measure_radius": r_meas,
        }

    return taichi_sph.Setup(physics=physics, particles={"x": x, "v": v, "m": m, "h": h, "u": u},
                            t_end=p["t_end"], n_snapshots=p["n_snapshots"], monitors={"error": error},
                            notes={"lattice_spacing": dx, "radius": RADIUS})


if __name__ == "__main__":
    taichi_sph.cli.scene_main(__file__)
