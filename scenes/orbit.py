"""Two point-like bodies on a Kepler orbit: gravity only (no hydro is built), against the analytic orbit.

Bodies of masses m1, m2 start at periapsis of a relative orbit with semi-major
axis a and eccentricity e, in the centre-of-mass frame, G = 1. Their softening
length is far below the periapsis distance, so the forces are Newtonian. After
``orbits`` periods P = 2 pi sqrt(a^3 / (G (m1 + m2))) the relative position is
compared with the analytic Kepler solution (Murray & Dermott 1999, sec. 2.4:
mean anomaly M = 2 pi t / P, Kepler's equation E - e sin E = M solved by Newton).
Metrics: relative energy error, relative angular-momentum error, and the phase
error (angle between the simulated and the analytic separation vectors, radians).
"""
import math

import numpy as np

import taichi_sph
from taichi_sph.integrators import NAMES as INTEGRATORS
from taichi_sph.params import Param, gravity_precision

DESCRIPTION = "two point masses on a Kepler orbit (gravity only) against the analytic orbit"

PARAMETERS = [
    Param("m1", 1.0, "mass of body 1", low=1e-6, high=1e6),
    Param("m2", 1e-3, "mass of body 2", low=1e-9, high=1e6),
    Param("a", 1.0, "semi-major axis", low=1e-3, high=1e3),
    Param("e", 0.5, "eccentricity", low=0.0, high=0.95),
    Param("orbits", 10.0, "number of orbital periods simulated", low=0.01, high=1000.0),
    Param("steps_per_orbit", 4000, "step cap P / steps_per_orbit (the step of the fixed-step integrators)",
          low=10, high=10_000_000, kind=int),
    Param("integrator", "leapfrog", "time integrator", choices=INTEGRATORS, kind=str),
    Param("rtol", 1e-6, "relative tolerance of the adaptive integrators", low=1e-15, high=1e30),
    Param("atol", 1e-9, "absolute tolerance (in units of the system's size / velocity scale)", low=0.0,
          high=1e30),
    Param("n_snapshots", 10, "snapshots written after the initial one", low=1, high=10000, kind=int),
    # f64: the integrator checks reach 1e-11 in energy, where f32 pair forces would dominate (N = 2 costs nothing)
    gravity_precision("f64"),
]

G = 1.0


def kepler_separation(t, a, e, mu):
    """Relative position (x, y) at time t after periapsis (periapsis on +x)."""
    n_mean = math.sqrt(mu / a**3)
    M = math.fmod(n_mean * t, 2 * math.pi)
    E = M if e < 0.8 else math.pi
    for _ in range(100):
        dE = (E - e * math.sin(E) - M) / (1 - e * math.cos(E))
        E -= dE
        if abs(dE) < 1e-15:
            break
    return np.array([a * (math.cos(E) - e), a * math.sqrt(1 - e * e) * math.sin(E)])


def setup(p):
    m1, m2, a, e = p["m1"], p["m2"], p["a"], p["e"]
    mu = G * (m1 + m2)
    period = 2 * math.pi * math.sqrt(a**3 / mu)
    rp = a * (1 - e)
    vp = math.sqrt(mu * (1 + e) / rp)
    rel_x = np.array([rp, 0.0, 0.0])
    rel_v = np.array([0.0, vp, 0.0])
    x = np.array([-m2 / (m1 + m2) * rel_x, m1 / (m1 + m2) * rel_x])
    v = np.array([-m2 / (m1 + m2) * rel_v, m1 / (m1 + m2) * rel_v])
    softening = 1e-4 * rp
    physics = taichi_sph.Physics(dim=3, hydro=False, gravity_softening="cubic_spline", G=G, viscosity=None,
                                 integrator=p["integrator"], rtol=p["rtol"], atol=p["atol"], accel_factor=1e6,
                                 gravity_precision=p["gravity_precision"],
                                 dt_max=period / p["steps_per_orbit"])
    energy0 = 0.5 * (m1 * vp**2 * (m2 / (m1 + m2)) ** 2 + m2 * vp**2 * (m1 / (m1 + m2)) ** 2) - G * m1 * m2 / rp
    ang0 = m1 * m2 / (m1 + m2) * rp * vp

    def error(particles, t):
        xs, vs = particles["x"], particles["v"]
        rel = xs[1] - xs[0]
        relv = vs[1] - vs[0]
        r = np.linalg.norm(rel)
        red = m1 * m2 / (m1 + m2)
        energy = 0.5 * red * relv @ relv - G * m1 * m2 / r
        ang = red * np.cross(rel, relv)[2]
        exact = kepler_separation(t, a, e, mu)
        # the angle from atan2(|cross|, dot): arccos of the cosine loses all digits below ~1e-8 rad
        cross = rel[0] * exact[1] - rel[1] * exact[0]
        return {"energy_error": abs(energy - energy0) / abs(energy0), "angular_momentum_error": abs(ang - ang0) / ang0,
                "phase_error": float(np.arctan2(abs(cross), np.dot(rel[:2], exact))),
                "position_error": float(np.linalg.norm(rel[:2] - exact) / a)}

    return taichi_sph.Setup(physics=physics, particles={"x": x, "v": v, "m": np.array([m1, m2]),
                                                          "h": np.full(2, softening)},
                            t_end=p["orbits"] * period, n_snapshots=p["n_snapshots"], monitors={"error": error},
                            notes={"period": period})


if __name__ == "__main__":
    taichi_sph.cli.scene_main(__file__)
