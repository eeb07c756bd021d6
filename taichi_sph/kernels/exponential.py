"""The exponential kernel of Wood (1981, MNRAS 194, 201), used for the seed's Moon runs.

W(r, h) = e^{-r/h} / (8 pi h^3) in 3D (e^{-x}/(2 pi h^2) in 2D, e^{-x}/(2h) in 1D;
docs/physics.md section 2). Its support is infinite; here it is truncated at
q = r/h < ``support`` (default 10) and renormalised so the truncated kernel still
integrates to 1. The mass fraction the cut removes in 3D is
e^{-q_c}(1 + q_c + q_c^2/2) (= 2.8e-3 at q_c = 10; 5.2e-4 at 12), and the
relative density error of a uniform medium is of that order (the truncated kernel's
normalisation, support and derivatives are tested in tests/test_kernels.py). e^-x comes from :func:`exp_neg` (no library call
in the pair loops; the exponential softening of direct gravity uses it too).
"""
import math

import taichi as ti

from .base import Kernel

# e^-x for 0 <= x <= 50 without a libm call, so loops over pairs vectorise (direct
# gravity's exponential softening) and no pair pays for a library call (this kernel).
# Range reduction e^y = 2^k e^r, k = round(y / ln 2), r = y - k ln 2 in
# [-ln2/2, ln2/2] (Cody & Waite 1980, "Software Manual for the Elementary
# Functions", with ln 2 split into a high part with trailing zero bits and a low
# part, the constants of fdlibm's e_exp.c for f64); e^r by its Taylor series to
# degree 13 (f64: truncation 4e-18) or 7 (f32: 5e-9); 2^k built from its IEEE
# exponent bits. Measured relative error (tests/test_kernels.py): <= 1 eps for x < 1,
# <= 3 eps for x < 5, <= 5 eps for x < 10 (the kernel's support), growing to ~23 eps
# at x = 50 where fast-math reassociation undoes part of the split;
# there e^-x is < 1e-21 of the terms it is added to.
_EXP_CONSTS = {
    "f64": {"ln2_hi": 6.93147180369123816490e-01, "ln2_lo": 1.90821492927058770002e-10, "degree": 13},
    "f32": {"ln2_hi": 0.693359375, "ln2_lo": -2.12194440e-4, "degree": 7},
}
_LOG2E = 1.4426950408889634


def precision_of(T) -> str:
    """"f64" or "f32" for a Taichi float type."""
    return "f64" if T == ti.f64 else "f32"


def _exp_const(key, T):
    c = _EXP_CONSTS[precision_of(T)]
    if key == "taylor":
        return tuple(1.0 / math.factorial(k) for k in range(c["degree"] + 1))
    return c[key]


@ti.func
def exp_neg(x, T: ti.template()):
    """e^-x for 0 <= x <= 50 in float type ``T`` (range reduction + Taylor series; see above)."""
    coef = ti.static(_exp_const("taylor", T))
    y = -x
    kf = ti.floor(y * T(_LOG2E) + T(0.5))
    r = (y - kf * T(ti.static(_exp_const("ln2_hi", T)))) - kf * T(ti.static(_exp_const("ln2_lo", T)))
    p = T(0.0)
    for k in ti.static(range(len(coef) - 1, -1, -1)):
        p = p * r + T(coef[k])
    scale = T(0.0)  # 2^k from its IEEE-754 exponent field (k >= -73 here: no subnormals)
    if ti.static(T == ti.f64):
        scale = ti.bit_cast((ti.cast(kf, ti.i64) + 1023) << 52, ti.f64)
    else:
        scale = ti.bit_cast((ti.cast(kf, ti.i32) + 127) << 23, ti.f32)
    return p * scale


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

    @property
    def real(self):
        """The Taichi float type of the running backend's particle fields."""
        from .. import backend

        return backend.current().real

    @ti.func
    def f(self, q):
        T = self.real
        res = T(0.0)
        if q < self.support:
            res = exp_neg(q, T)
        return res

    @ti.func
    def df(self, q):
        T = self.real
        res = T(0.0)
        if q < self.support:
            res = -exp_neg(q, T)
        return res
