"""Radial density profiles of spherical bodies: the hydrostatic profile as an SPH sum sees it.

An SPH density is a kernel average, rho_i = sum_j m_j W(|x_i - x_j|, h_i), so even
particles placed exactly on a profile rho(r) measure the *smoothed* profile

    rho_W(r, h) = integral rho(r') W(|x - x'|, h) d^3x'
                = 2 pi integral_0^inf rho(r') r'^2 I(r, r') dr',
    I(r, r')    = integral_{-1}^{1} W(sqrt(r^2 + r'^2 - 2 r r' mu), h) dmu
                = (1 / (r r')) integral_{|r-r'|}^{r+r'} W(s, h) s ds

(the substitution s^2 = r^2 + r'^2 - 2 r r' mu; I -> 2 W(r', h) as r -> 0). Near a
density jump (the core-mantle boundary, the surface) and where the profile curves
(the centre) rho_W differs from rho by several per cent at h ~ 0.1-0.2 R, which is
the resolution of a few thousand particles (Kegerreis et al. 2019, MNRAS 487, 5029,
sec. 3, discuss the same smoothing of boundaries in settled SWIFT planets).

rho_W is what particles *placed* on the profile measure. A body *settled* at its
profile's temperature is a different thing: its pressure must carry the weight above
it, pressure is a function of the SPH density, so away from the boundaries the
particles rearrange until their SPH density is the hydrostatic rho itself (measured:
0.2-0.4% at N = 600-1000), above rho_W where the profile curves. rho_W stays the
reference within a kernel of the core boundary, where no arrangement of one kernel
sum can reproduce a jump.

The integral is done per particle with the simulation's own kernel code (a Taichi
kernel): Gauss-Legendre in s and the midpoint rule in r' over the kernel's support.
"""
import functools

import numpy as np
import taichi as ti

from ..kernels import make_kernel

N_RADIAL = 256  # midpoint nodes in r' over [r - support h, r + support h] (clipped to [0, surface])
N_SEPARATION = 24  # Gauss-Legendre nodes in s
N_TABLE = 8192  # the profile resampled on a uniform grid in r for interpolation inside the kernel


@functools.lru_cache(maxsize=None)
def _kernel(name):
    return make_kernel(name, 3)  # one instance per kernel: each new instance would compile _smoothed again


@ti.kernel
def _smoothed(kern: ti.template(), r: ti.types.ndarray(), h: ti.types.ndarray(), table: ti.types.ndarray(),
              dr_table: ti.f64, surface: ti.f64, nodes: ti.types.ndarray(), weights: ti.types.ndarray(), out: ti.types.ndarray()):
    for i in range(r.shape[0]):
        ri, hi = ti.cast(r[i], ti.f64), ti.cast(h[i], ti.f64)
        reach = kern.support * hi
        lo = ti.max(ri - reach, 0.0)
        width = ti.min(ri + reach, surface) - lo  # the density is zero beyond the surface
        dr = width / N_RADIAL
        total = ti.cast(0.0, ti.f64)
        for k in range(N_RADIAL * (width > 0.0)):
            rp = lo + (k + 0.5) * dr
            pos = rp / dr_table  # linear interpolation in the table
            j = ti.min(ti.cast(ti.floor(pos), ti.i32), table.shape[0] - 2)
            f = pos - j
            rho = (1.0 - f) * table[j] + f * table[j + 1]
            if rho > 0.0:
                inner = ti.cast(0.0, ti.f64)
                if ri * rp < 1e-12 * hi * hi:
                    inner = 2.0 * kern.w(rp, hi)
                else:
                    a = ti.abs(ri - rp)
                    b = ti.min(ri + rp, reach)
                    if b > a:
                        half, mid = 0.5 * (b - a), 0.5 * (b + a)
                        for q in range(nodes.shape[0]):
                            s = mid + half * nodes[q]
                            inner += weights[q] * half * kern.w(s, hi) * s
                        inner /= ri * rp
                total += rho * rp * rp * inner * dr
        out[i] = 2.0 * np.pi * total


def smoothed_profile_density(profile_r, profile_rho, r, h, kernel="cubic_spline") -> np.ndarray:
    """rho_W(r_i, h_i): the SPH density of the spherical profile (profile_r, profile_rho) at each radius r_i.

    ``profile_r`` must be non-decreasing (a repeated radius marks a density jump) and the
    density is zero beyond its last radius. Units are those of the inputs.
    """
    profile_r = np.asarray(profile_r, dtype=np.float64)
    profile_rho = np.asarray(profile_rho, dtype=np.float64)
    if profile_r.ndim != 1 or profile_r.shape != profile_rho.shape or len(profile_r) < 2:
        raise ValueError("profile_r, profile_rho: 1-D arrays of the same length (at least 2) are required")
    if np.any(np.diff(profile_r) < 0):
        raise ValueError("profile_r: radii must be non-decreasing")
    grid = np.linspace(0.0, profile_r[-1], N_TABLE)
    table = np.interp(grid, profile_r, profile_rho)
    nodes, weights = np.polynomial.legendre.leggauss(N_SEPARATION)
    r = np.ascontiguousarray(r, dtype=np.float64)
    h = np.ascontiguousarray(np.broadcast_to(h, r.shape), dtype=np.float64)
    out = np.zeros_like(r)
    _smoothed(_kernel(kernel), r, h, table, grid[1] - grid[0], grid[-1], nodes, weights, out)
    return out


def profile_errors(profile_r, profile_rho, *, x, m, rho, h, radius, core_radius=0.0, kernel="cubic_spline") -> dict:
    """How far a spherical body's SPH densities are from its hydrostatic profile.

    Radii are measured from the centre of mass. Returned (each a mean of |rho_i / rho_ref(r_i) - 1|):

    * ``interior``: against rho(r) itself, over particles more than 1.5 h from the surface and from the
      core boundary (None when there are none: a low resolution where h spans the layers) -- the
      measure of a settled body's equilibrium;
    * ``smoothed``: against rho_W (the profile as the SPH sum sees it, :func:`smoothed_profile_density`),
      over the particles whose kernel does not reach the surface (r_i < radius - support h_i) -- the
      measure of a placement (a settled body sits a few per cent above rho_W at its centre);
    * ``all``: against rho(r), over all particles (the surface and the core boundary dominate it).
    """
    r = np.linalg.norm(x - (m[:, None] * x).sum(0) / m.sum(), axis=1)
    rho_ref = np.interp(r, profile_r, profile_rho)
    rel = np.abs(rho / rho_ref - 1.0)
    h_med = np.median(h)
    interior = (r < radius - 1.5 * h_med) & (np.abs(r - core_radius) > 1.5 * h_med)
    inside = r < radius - _kernel(kernel).support * h
    rho_w = smoothed_profile_density(profile_r, profile_rho, r[inside], h[inside], kernel)
    return {"smoothed": float(np.mean(np.abs(rho[inside] / rho_w - 1.0))) if inside.any() else None,
            "interior": float(rel[interior].mean()) if interior.any() else None,
            "all": float(rel.mean())}
