"""Noh (1987) implosion: a cold ideal gas streaming uniformly towards the origin.

Reference: W. F. Noh, "Errors for calculations of strong shocks using an
artificial viscosity and an artificial heat flux", J. Comput. Phys. 72, 78-120
(1987), sec. 2 (planar, cylindrical and spherical test problems); the
general-gamma, general-dimension form as in e.g. Liska & Wendroff, SIAM J. Sci.
Comput. 25, 995 (2003).  docs/physics.md sec. 8: rho0 = 1, v = -r_hat, P ~ 0,
gamma = 5/3, shock speed 1/3, post-shock density 4, 16, 64 in 1D, 2D, 3D.

Initial data (t = 0): rho = rho0, p = 0, v = -v0 r_hat.  A shock starts at the
origin and moves outwards at constant speed D, leaving gas at rest.

Derivation (dimensionless; j = dim = 1, 2, 3 for planar, cylindrical, spherical):

* pre-shock (r > D t): the cold gas moves ballistically, r(t) = r_0 - v0 t, so
  mass conservation in a shell, rho r^(j-1) dr = rho0 r_0^(j-1) dr_0, gives
  rho = rho0 (1 + v0 t / r)^(j-1), v = -v0, p = 0;
* at the shock the strong-shock jump (upstream pressure 0) has compression
  rho2/rho1 = (gamma + 1)/(gamma - 1); mass flux rho1 (v0 + D) = rho2 D then gives
  D = (gamma - 1) v0 / 2 (1/3 for gamma = 5/3);
* ahead of the shock rho1 = rho0 (1 + v0/D)^(j-1) = rho0 ((gamma+1)/(gamma-1))^(j-1),
  so the post-shock density is rho2 = rho0 ((gamma+1)/(gamma-1))^j (4, 16, 64 for 5/3);
* momentum flux: p2 = rho1 (v0 + D) v0 = rho2 D v0 = (gamma - 1) rho2 v0^2 / 2,
  i.e. the specific internal energy behind the shock is u2 = v0^2 / 2 (all kinetic
  energy is thermalised).  Post-shock: rho2, p2, v = 0, uniform.

Units: any consistent set (dimensionless in the verification scenes).
"""
from __future__ import annotations

import numpy as np

__all__ = ["noh_shock_radius", "noh_solution"]


def noh_shock_radius(t, gamma=5.0 / 3.0, v0=1.0):
    """Shock radius r_s = D t, D = (gamma - 1) v0 / 2 (derivation in the module docstring)."""
    return 0.5 * (gamma - 1.0) * v0 * np.asarray(t, dtype=float)


def noh_solution(r, t, gamma=5.0 / 3.0, dim=3, rho0=1.0, v0=1.0) -> dict:
    """Exact Noh solution at radii ``r`` (>= 0; |x| in 1D) and time ``t`` >= 0.

    Returns a dict of arrays shaped like ``r``: density ``rho``, pressure ``p``,
    radial velocity ``v`` (negative = inflow) and specific internal energy ``u``.
    The shock itself (r = r_s) is assigned to the post-shock state.  At t = 0,
    and at r = 0 before any shock exists, v = -v0 for r > 0 and v = 0 at r = 0.
    """
    if dim not in (1, 2, 3):
        raise ValueError(f"dim must be 1, 2 or 3, got {dim}")
    gamma = float(gamma)
    if not gamma > 1.0:
        raise ValueError(f"gamma must be > 1, got {gamma}")
    t = float(t)
    if t < 0.0:
        raise ValueError(f"t must be >= 0, got {t}")
    r = np.abs(np.asarray(r, dtype=float))
    r_s = float(noh_shock_radius(t, gamma, v0))
    compression = (gamma + 1.0) / (gamma - 1.0)
    rho2 = rho0 * compression**dim
    p2 = 0.5 * (gamma - 1.0) * rho2 * v0**2

    post = (r <= r_s) if t > 0.0 else np.zeros(r.shape, dtype=bool)
    pre = ~post
    rho = np.empty(r.shape)
    p = np.zeros(r.shape)
    v = np.zeros(r.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = np.where(r > 0.0, 1.0 + v0 * t / np.where(r > 0.0, r, 1.0), 1.0)
    rho[pre] = rho0 * factor[pre] ** (dim - 1)
    v[pre] = np.where(r[pre] > 0.0, -v0, 0.0)
    rho[post] = rho2
    p[post] = p2
    u = p / ((gamma - 1.0) * rho)
    return dict(rho=rho, p=p, v=v, u=u)
