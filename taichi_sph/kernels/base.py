"""The SPH kernel interface.

A kernel is W(r, h) = sigma_d / h^d * f(q), q = r / h, with compact support
``q < support`` (support 2 for the kernels here, so the "2h" convention of
Monaghan & Lattanzio 1985 and the seed). Subclasses give the shape ``f(q)``,
its derivative ``df(q)`` and the normalisations ``sigma`` for d = 1, 2, 3;
this base class turns them into W, dW/dr and dW/dh (Price 2012, JCP 231, 759,
eqs. 9-10: dW/dh = -(d f + q f') sigma / h^(d+1)).
"""

import taichi as ti


@ti.data_oriented
class Kernel:
    name = "kernel"
    support = 2.0  # in units of h
    sigma: dict[int, float] = {}
    default_eta = 1.2  # h = eta (m / rho)^(1/d)  (Price 2012, eq. 10)
    f0 = 1.0  # f(0), the kernel's peak in units of sigma / h^d (1 for every kernel here)

    def __init__(self, dim: int):
        if dim not in (1, 2, 3):
            raise ValueError(f"dim={dim}: allowed values are 1, 2, 3")
        self.dim = dim
        self.norm = self.sigma[dim]

    def min_eta(self) -> float:
        """The smallest eta for which rho(h) = m (eta/h)^d has a root: eta^d = sigma_d f(0) (below it
        a particle's own kernel peak exceeds the density its h asks for, at every h)."""
        return (self.norm * self.f0) ** (1.0 / self.dim)

    @ti.func
    def inv_h_pow(self, h):
        """1 / h^d by multiplication (no pow call in the pair loop)."""
        return self.pow_d(1.0 / h)

    @ti.func
    def pow_d(self, ih):
        """ih^d by multiplication."""
        res = ih
        for _ in ti.static(range(self.dim - 1)):
            res *= ih
        return res

    @ti.func
    def terms(self, r, ih):
        """(W, dW/dr, dW/dh) at separation r for 1/h = ``ih``, from one evaluation of f and f'
        (the pair loops' form: no division)."""
        q = r * ih
        f = self.f(q)
        df = self.df(q)
        nd = self.norm * self.pow_d(ih)
        return nd * f, nd * ih * df, -nd * ih * (self.dim * f + q * df)

    @ti.func
    def dw_dr_ih(self, r, ih):
        """dW/dr at separation r for 1/h = ``ih`` (no division)."""
        return self.norm * self.pow_d(ih) * ih * self.df(r * ih)

    @ti.func
    def w(self, r, h):
        return self.norm * self.inv_h_pow(h) * self.f(r / h)

    @ti.func
    def dw_dr(self, r, h):
        return self.norm * self.inv_h_pow(h) / h * self.df(r / h)

    @ti.func
    def dw_dh(self, r, h):
        q = r / h
        return -self.norm * self.inv_h_pow(h) / h * (self.dim * self.f(q) + q * self.df(q))
