"""Gresho-Chan vortex: a stationary, rotating, pressure-supported 2D flow.

References: P. M. Gresho and S. T. Chan, "On the theory of semi-implicit
projection methods for viscous incompressible flow and its implementation via
a finite element method that also introduces a nearly consistent mass
matrix. Part 2: Implementation", Int. J. Numer. Meth. Fluids 11, 621-659
(1990); compressible form with rho = 1 and gamma = 5/3 as in R. Liska and
B. Wendroff, SIAM J. Sci. Comput. 25, 995-1017 (2003) (their "Gresho vortex"
test), and docs/physics.md sec. 8:

    v_phi = 5 r          (r < 0.2)
            2 - 5 r      (0.2 <= r < 0.4)
            0            (r >= 0.4)
    P     = 5 + 12.5 r^2                          (r < 0.2)
            9 + 12.5 r^2 - 20 r + 4 ln(5 r)       (0.2 <= r < 0.4)
            3 + 4 ln 2                            (r >= 0.4)

P balances the centrifugal force, dP/dr = rho v_phi^2 / r, so the flow is an
exact steady solution of the Euler equations for any gamma; v_phi and P are
continuous at r = 0.2 and 0.4.  Units: dimensionless.
"""
from __future__ import annotations

import numpy as np

__all__ = ["gresho_solution"]


def gresho_solution(r) -> dict:
    """Stationary Gresho-Chan vortex at cylindrical radii ``r`` (>= 0).

    Returns a dict of arrays shaped like ``r``: azimuthal velocity ``v_phi``,
    pressure ``p`` and the (uniform) density ``rho`` = 1.
    """
    r = np.abs(np.asarray(r, dtype=float))
    inner = r < 0.2
    ring = (r >= 0.2) & (r < 0.4)
    v_phi = np.zeros(r.shape)
    v_phi[inner] = 5.0 * r[inner]
    v_phi[ring] = 2.0 - 5.0 * r[ring]
    p = np.full(r.shape, 3.0 + 4.0 * np.log(2.0))
    p[inner] = 5.0 + 12.5 * r[inner] ** 2
    rr = r[ring]
    p[ring] = 9.0 + 12.5 * rr**2 - 20.0 * rr + 4.0 * np.log(5.0 * rr)
    return dict(v_phi=v_phi, p=p, rho=np.ones(r.shape))
