"""M4 cubic spline (Monaghan & Lattanzio 1985, A&A 149, 135; the seed's second kernel).

f(q) = 1 - 3/2 q^2 + 3/4 q^3 (0 <= q < 1); 1/4 (2 - q)^3 (1 <= q < 2); 0 beyond.
sigma = 2/3, 10/(7 pi), 1/pi in 1, 2, 3 D (docs/physics.md section 2).
"""
import math

import taichi as ti

from .base import Kernel


@ti.data_oriented
class CubicSpline(Kernel):
    name = "cubic_spline"
    support = 2.0
    sigma = {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}
    default_eta = 1.2

    @ti.func
    def f(self, q):
        s = ti.max(2.0 - q, 0.0)  # branch-free: both pieces evaluated, one selected
        return ti.select(q < 1.0, 1.0 - 1.5 * q * q + 0.75 * q * q * q, 0.25 * s * s * s)

    @ti.func
    def df(self, q):
        s = ti.max(2.0 - q, 0.0)
        return ti.select(q < 1.0, -3.0 * q + 2.25 * q * q, -0.75 * s * s)
