"""Sod (1978) shock tube, checked against the exact Riemann solution (Toro 2009, ch. 4).

1D (default): equal-mass particles on [-1, 1], the discontinuity at x = 0; the
ends are free and far enough that their rarefactions do not reach the measured
window [-0.5, 0.5] by t = 0.2. dim = 3: the same tube on lattices, periodic in y
and z. Error: L1 of density over the window, (1/N) sum |rho_i - rho_exact(x_i)|.
"""
import numpy as np

import taichi_sph
from taichi_sph.analysis.exact import riemann_solution
from taichi_sph.eos.ideal_gas import IdealGas
from taichi_sph.ic.lattice import cubic_lattice
from taichi_sph.kernels import make_kernel
from taichi_sph.params import Param, integration, numerics, viscosity

DESCRIPTION = "Sod shock tube (1D, or 3D periodic in y, z) against the exact Riemann solution"

PARAMETERS = [
    Param("dim", 1, "dimension", choices=(1, 3), kind=int),
    Param("rho_left", 1.0, "left density", low=1e-6, high=1e6),
    Param("p_left", 1.0, "left pressure", low=1e-10, high=1e10),
    Param("v_left", 0.0, "left velocity", low=-100, high=100),
    Param("rho_right", 0.125, "right density", low=1e-6, high=1e6),
    Param("p_right", 0.1, "right pressure", low=1e-10, high=1e10),
    Param("v_right", 0.0, "right velocity", low=-100, high=100),
    Param("gamma", 1.4, "adiabatic index", low=1.01, high=3.0),
    Param("n", 400, "particles per unit length on the left", low=10, high=100000, kind=int),
    Param("t_end", 0.2, "end time", low=0.0, high=10.0),
    Param("alpha", 1.0, "artificial viscosity alpha", low=0.0, high=10.0),
    Param("balsara", False, "Balsara switch (off for 1D tubes: no shear)", kind=bool),
    *numerics(n_snapshots=4),
]

WINDOW = (-0.5, 0.5)
HALF_LENGTH = 1.0


def _tube_1d(p):
    dx_l = 1.0 / p["n"]
    m = p["rho_left"] * dx_l
    dx_r = m / p["rho_right"]
    x_l = -HALF_LENGTH + (np.arange(int(round(HALF_LENGTH / dx_l))) + 0.5) * dx_l
    x_r = (np.arange(int(round(HALF_LENGTH / dx_r))) + 0.5) * dx_r
    return np.concatenate([x_l, x_r])[:, None], np.full(len(x_l) + len(x_r), m), len(x_l), (0.0,)


def _tube_3d(p):
    """Left lattice spacing 1/n; the right lattice as close to cubic as the periodic width allows."""
    dx_l = 1.0 / p["n"]
    ratio = p["rho_left"] / p["rho_right"]
    dx_r_ideal = dx_l * ratio ** (1.0 / 3.0)
    n_side_r = 6
    width = n_side_r * max(dx_r_ideal, dx_l)
    n_side_l = max(1, int(round(width / dx_l)))
    width = n_side_l * dx_l
    n_side_r = max(1, int(round(width / dx_r_ideal)))
    m = p["rho_left"] * dx_l**3
    dx_r_x = m / (p["rho_right"] * (width / n_side_r) ** 2)
    left = cubic_lattice((int(round(HALF_LENGTH / dx_l)), n_side_l, n_side_l), (-HALF_LENGTH, 0, 0), (0, width, width))
    nx_r = int(round(HALF_LENGTH / dx_r_x))
    right = cubic_lattice((nx_r, n_side_r, n_side_r), (0, 0, 0), (nx_r * dx_r_x, width, width))
    x = np.concatenate([left, right])
    return x, np.full(len(x), m), len(left), (0.0, width, width)


def setup(p):
    x, m, n_left, box = (_tube_1d if p["dim"] == 1 else _tube_3d)(p)
    left = np.arange(len(m)) < n_left
    rho = np.where(left, p["rho_left"], p["rho_right"])
    pres = np.where(left, p["p_left"], p["p_right"])
    v = np.zeros_like(x)
    v[:, 0] = np.where(left, p["v_left"], p["v_right"])
    u = pres / ((p["gamma"] - 1.0) * rho)
    kernel = make_kernel(p["kernel"], p["dim"])
    eta = max(kernel.default_eta, 1.2 * kernel.min_eta())  # the exponential kernel in 1D needs more
    h = eta * (m / rho) ** (1.0 / p["dim"])
    physics = taichi_sph.Physics(
        dim=p["dim"], eos=IdealGas(p["gamma"]), kernel=p["kernel"], eta=eta, box=box,
        viscosity=viscosity(p),
        **integration(p),
    )

    def error(particles, t):
        xs = particles["x"][:, 0]
        inside = (xs > WINDOW[0]) & (xs < WINDOW[1])
        exact = riemann_solution(xs[inside], t, p["rho_left"], p["p_left"], p["v_left"],
                                 p["rho_right"], p["p_right"], p["v_right"], p["gamma"])
        drho = np.abs(particles["rho"][inside] - exact["rho"])
        return {"L1_density": float(drho.mean()),
                "L1_velocity": float(np.abs(particles["v"][inside, 0] - exact["v"]).mean()),
                "L1_pressure": float(np.abs(particles["P"][inside] - exact["p"]).mean()),
                "window": list(WINDOW)}

    return taichi_sph.Setup(physics=physics, particles={"x": x, "v": v, "m": m, "h": h, "u": u},
                            t_end=p["t_end"], n_snapshots=p["n_snapshots"], monitors={"error": error})


if __name__ == "__main__":
    taichi_sph.cli.scene_main(__file__)
