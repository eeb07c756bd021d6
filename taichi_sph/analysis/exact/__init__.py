"""Exact / semi-analytic solutions of the verification problems (docs/physics.md sec. 8).

Pure numpy (scipy.integrate for the Sedov energy integral and ODE check); no Taichi.
All quantities are dimensionless (any consistent unit system works).
"""
from .gresho import gresho_solution
from .noh import noh_shock_radius, noh_solution
from .riemann import riemann_solution, riemann_wave_structure, star_state
from .sedov import sedov_profile, sedov_shock_radius, sedov_xi0

__all__ = [
    "riemann_solution",
    "riemann_wave_structure",
    "star_state",
    "sedov_xi0",
    "sedov_shock_radius",
    "sedov_profile",
    "noh_solution",
    "noh_shock_radius",
    "gresho_solution",
]
