"""Artificial viscosity settings: Monaghan & Gingold (1983) / Monaghan (1992) with the Balsara switch.

Pi_ij = (-alpha cbar_ij mu_ij + beta mu_ij^2) / rhobar_ij for approaching pairs,
mu_ij = h_ij v_ij.r_ij / (r_ij^2 + eta^2 h_ij^2), eta^2 = 0.01 (docs/physics.md section 4),
multiplied by (f_i + f_j)/2 with f = |div v| / (|div v| + |curl v| + 1e-4 c/h)
(Balsara 1995, J. Comput. Phys. 121, 357) when ``balsara`` is on.
"""
from dataclasses import dataclass


@dataclass(frozen=True)
class Viscosity:
    alpha: float = 1.0
    beta: float = 2.0
    balsara: bool = True
    eta2: float = 0.01

    def __post_init__(self):
        for name in ("alpha", "beta"):
            value = getattr(self, name)
            if not 0.0 <= value <= 10.0:
                raise ValueError(f"viscosity {name}={value}: allowed range is [0, 10]")
