"""The exponential kernel of Wood (1981, MNRAS 194, 201), used for the seed's Moon runs.

W(r, h) = e^{-r/h} / (8 pi h^3) in 3D (e^{-x}/(2 pi h^2) in 2D, e^{-x}/(2h) in 1D;
docs/physics.md section 2). Its support is infinite; here it is truncated at
q = r/h < ``support`` (default 10) and renormalised so the truncated kernel still
integrates to 1. The mass fraction the cut removes in 3D is
e^{-q_c}(1 + q_c + q_c^2/2) (= 2.8e-3 at q_c = 10; 5.2e-4 at 12), and the
relative density error of a uniform medium is of that order (tested in
tests/test_kernels_exponential.py).
"""
import math

import taichi as ti

from .base import Kernel


def tail_fraction(q_cut: float, dim: int) -> float:
    """Fraction of the untruncated kernel's integral beyond q_cut in ``dim`` dimensions."""
    poly = {1: 1.0, 2: 1.0 + q_cut, 3: 1.0 + q_cut + 0.5 * q_cut**2}[dim]
    return math.exp(-q_cut) * poly


@ti.data_oriented
class Exponential(Kernel):
    name = "exponential"
    support = 10.0
    # The grad-h equation rho(h) = m (eta/h)^d has a root only for eta^d > sigma_d f(0) (eta > 0.342 in
    # 3D): below that the particle's own kernel peak alone exceeds the density asked for. eta 0.5
    # (~520 neighbours in 3D within the cut) leaves the self term a third of the density; the
    # width of M4 at eta 1.2 is eta 0.3, usable with fixed smoothing lengths only (numerics=seed).
    default_eta = 0.5

    def __init__(self, dim: int, support: float | None = None):
        if support is not None:
            if not 4.0 <= support <= 40.0:
                raise ValueError(f"exponential kernel support={support}: allowed range is [4, 40] h")
            self.support = float(support)
        self.sigma = {d: s / (1.0 - tail_fraction(self.support, d))
                      for d, s in {1: 0.5, 2: 1.0 / (2.0 * math.pi), 3: 1.0 / (8.0 * math.pi)}.items()}
        super().__init__(dim)

    @ti.func
    def f(self, q):
        res = 0.0
        if q < self.support:
            res = ti.exp(-q)
        return res

    @ti.func
    def df(self, q):
        res = 0.0
        if q < self.support:
            res = -ti.exp(-q)
        return res
