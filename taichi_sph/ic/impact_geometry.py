"""Two-body impact geometry: where to put the target and impactor so that they touch as asked.

Pure numpy/scipy (no Taichi).  All quantities are in *any consistent units*; the caller
passes Newton's constant ``G`` in those units (e.g. ``taichi_sph.units.PLANETARY.G`` =
19.98 for Earth masses, Earth radii and hours, or ``G_SI`` for SI).

Problem
-------
Two point masses M_t (target) and M_i (impactor) with radii R_t, R_i.  Their relative
motion r = r_i - r_t obeys the Kepler problem

    d^2 r / dt^2 = -mu r / |r|^3,      mu = G (M_t + M_i)                      (1)

(Murray & Dermott 1999, *Solar System Dynamics*, ch. 2).  "Contact" is the moment
the spheres touch, |r| = d_c = R_t + R_i, with relative speed v_contact.  The impact
angle theta is the angle between the relative velocity and the line of centres
(theta = 0 head-on, -> 90 deg grazing), so b = sin(theta) = |r x v| / (|r| |v|) at
contact (the impact parameter in units of R_t + R_i).  The mutual escape speed is

    v_esc = sqrt(2 G (M_t + M_i) / (R_t + R_i))                                (2)

(docs/physics.md sec. 9) and the energy integral (vis-viva; Murray & Dermott 1999 ch. 2)
gives the specific orbital energy of the relative orbit and the speed at infinity

    eps = v^2/2 - mu/|r| = (v_contact^2 - v_esc^2)/2,
    v_inf^2 = 2 eps = v_contact^2 - v_esc^2      (eps >= 0).                      (3)

The conic: specific angular momentum h = d_c v_contact b, semi-latus rectum
p = h^2/mu, eccentricity e = sqrt(1 + 2 eps h^2/mu^2), periapsis q = p/(1 + e)
(Murray & Dermott 1999 ch. 2; Battin 1999, *An Introduction to the
Mathematics and Methods of Astrodynamics*, rev. ed., ch. 3); a = -mu/(2 eps).

Tracing the orbit back from contact
-----------------------------------
The start state is found analytically, not by integrating (1).  Kepler's equation
(ellipse), the hyperbolic Kepler equation and Barker's equation (parabola) are the three
cases of one *universal* Kepler equation in the universal anomaly chi (Battin 1999,
ch. 4, "universal functions"; Curtis 2014, *Orbital Mechanics for Engineering
Students*, 3rd ed., sec. 3.7; Bate, Mueller & White 1971, sec. 4.3-4.4):

    sqrt(mu) dt = sigma0 chi^2 C(z) + (1 - alpha r0) chi^3 S(z) + r0 chi,          (4)
    r(chi)      = chi^2 C(z) + sigma0 chi (1 - z S(z)) + r0 (1 - z C(z)),          (5)

with alpha = 1/a = -2 eps/mu, z = alpha chi^2, sigma0 = r0 . v0 / sqrt(mu) and the
Stumpff functions C(z) = (1 - cos sqrt z)/z, S(z) = (sqrt z - sin sqrt z)/z^(3/2)
(continued to z < 0 with cosh/sinh; C(0) = 1/2, S(0) = 1/6).  The Lagrange coefficients
(Curtis 2014 sec. 3.7; Battin 1999 ch. 4)

    f = 1 - chi^2 C / r0,                g = dt - chi^3 S / sqrt(mu),
    fdot = sqrt(mu)/(r r0) (alpha chi^3 S - chi),   gdot = 1 - chi^2 C / r,         (6)

give r(t) = f r0 + g v0 and v(t) = fdot r0 + gdot v0.  Using (4)-(6) instead of picking
one of the three classical equations keeps the canonical case v_contact = v_esc (exactly
parabolic, e = 1) and its neighbours (e = 1 +- tiny, where E - e sin E cancels
catastrophically) accurate, and also covers the rectilinear head-on orbit (b = 0,
h = 0, where the true anomaly is undefined).  Since dt/dchi = r/sqrt(mu) > 0, (4) has a
single root for a given time (``t_before``); for a given start separation (``d_start``)
(5) is solved for chi on the branch where the bodies approach (chi from the apoapsis or
-infinity up to contact, where r is monotonic).  Both are bracketed and solved by
Brent's method (scipy.optimize.brentq).

Elliptic orbits (v_contact < v_esc): with ``d_start`` the start lies on the inbound
branch and d_start must not exceed the apoapsis Q = a (1 + e).  With ``t_before`` the
start may lie before the apoapsis (bodies still receding), but t_before must be shorter
than the time since the *previous* contact, P - 2 t_p (P = 2 pi sqrt(a^3/mu), t_p the
time from contact to periapsis from Kepler's equation, Murray & Dermott 1999 ch. 2),
otherwise the bodies would have overlapped in between.

Frame
-----
Centre-of-mass frame: r_t = -(M_i/M) r, r_i = (M_t/M) r (and the same for v), so
M_t r_t + M_i r_i = 0 and M_t v_t + M_i v_i = 0 (Murray & Dermott 1999 ch. 2).  The orbit
lies in the x-y plane with the angular momentum along +z, and the plane is rotated so
that the relative velocity at the start points along -x: the impactor comes in from the
+x side moving in -x, offset towards +y (the offset is the impact parameter at the
start; for a head-on collision the offset is zero, r along +x).  The total orbital
angular momentum in the COM frame is L = mu_red r x v with mu_red = M_t M_i/M and the
total orbital energy is mu_red eps (Murray & Dermott 1999 ch. 2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

__all__ = [
    "ImpactGeometry",
    "impact_initial_conditions",
    "mutual_escape_speed",
    "add_spin",
    "stumpff_c",
    "stumpff_s",
]


# ---------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------

def _finite(name, value):
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def _positive(name, value):
    x = _finite(name, value)
    if x <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return x


def _exactly_one(**options):
    given = [k for k, v in options.items() if v is not None]
    if len(given) != 1:
        names = ", ".join(options)
        what = "none" if not given else ", ".join(given)
        raise ValueError(f"give exactly one of {names} (got {what})")
    return given[0], options[given[0]]


def mutual_escape_speed(M_t, M_i, R_t, R_i, G):
    """Mutual escape speed v_esc = sqrt(2 G (M_t + M_i) / (R_t + R_i)) (docs/physics.md sec. 9).

    The relative speed at contact of two bodies that fell together from rest at infinity
    (energy integral, Murray & Dermott 1999 ch. 2).  Units: those of G, masses, radii.
    """
    M_t = _positive("M_t", M_t)
    M_i = _positive("M_i", M_i)
    R_t = _positive("R_t", R_t)
    R_i = _positive("R_i", R_i)
    G = _positive("G", G)
    return math.sqrt(2.0 * G * (M_t + M_i) / (R_t + R_i))


def stumpff_c(z):
    """Stumpff function C(z) = (1 - cos sqrt z)/z, continued to z <= 0.

    Curtis 2014 sec. 3.7; Battin 1999 ch. 4.  Series sum_k (-z)^k/(2k+2)! for
    |z| < 1 (avoids the 0/0 cancellation near the parabola).
    """
    z = float(z)
    if abs(z) < 1.0:
        term, total, k = 0.5, 0.5, 0
        while abs(term) > 1e-18 * abs(total):
            k += 1
            term *= -z / ((2 * k + 1) * (2 * k + 2))
            total += term
        return total
    if z > 0.0:
        return (1.0 - math.cos(math.sqrt(z))) / z
    return (math.cosh(math.sqrt(-z)) - 1.0) / (-z)


def stumpff_s(z):
    """Stumpff function S(z) = (sqrt z - sin sqrt z)/z^(3/2), continued to z <= 0.

    Curtis 2014 sec. 3.7; Battin 1999 ch. 4.  Series sum_k (-z)^k/(2k+3)! for
    |z| < 1.
    """
    z = float(z)
    if abs(z) < 1.0:
        term, total, k = 1.0 / 6.0, 1.0 / 6.0, 0
        while abs(term) > 1e-18 * abs(total):
            k += 1
            term *= -z / ((2 * k + 2) * (2 * k + 3))
            total += term
        return total
    if z > 0.0:
        s = math.sqrt(z)
        return (s - math.sin(s)) / s**3
    s = math.sqrt(-z)
    return (math.sinh(s) - s) / s**3


def _universal_time(chi, r0, sigma0, alpha, sqrt_mu):
    """Elapsed time for universal anomaly chi, eq. (4) of the module docstring."""
    z = alpha * chi * chi
    return (sigma0 * chi * chi * stumpff_c(z) + (1.0 - alpha * r0) * chi**3 * stumpff_s(z)
            + r0 * chi) / sqrt_mu


def _universal_radius(chi, r0, sigma0, alpha):
    """Separation for universal anomaly chi, eq. (5) of the module docstring."""
    z = alpha * chi * chi
    return (chi * chi * stumpff_c(z) + sigma0 * chi * (1.0 - z * stumpff_s(z))
            + r0 * (1.0 - z * stumpff_c(z)))


def _propagate(r0_vec, v0_vec, chi, dt, alpha, sqrt_mu):
    """State after universal anomaly chi (elapsed time dt) by the Lagrange f, g of eq. (6)."""
    r0 = float(np.linalg.norm(r0_vec))
    z = alpha * chi * chi
    C, S = stumpff_c(z), stumpff_s(z)
    f = 1.0 - chi * chi * C / r0
    g = dt - chi**3 * S / sqrt_mu
    r_vec = f * r0_vec + g * v0_vec
    r = float(np.linalg.norm(r_vec))
    fdot = sqrt_mu / (r * r0) * (alpha * chi**3 * S - chi)
    gdot = 1.0 - chi * chi * C / r
    return r_vec, fdot * r0_vec + gdot * v0_vec


def _rot_z(phi):
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# ---------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class ImpactGeometry:
    """Initial state of a two-body impact in the centre-of-mass frame (units of the input).

    Positions/velocities are 3-vectors; the orbit is in the x-y plane, L along +z, the
    relative velocity at the start along -x.  Orbit quantities refer to the relative
    (impactor minus target) Kepler orbit with mu = G (M_t + M_i).
    """

    pos_target: np.ndarray
    vel_target: np.ndarray
    pos_impactor: np.ndarray
    vel_impactor: np.ndarray
    M_t: float
    M_i: float
    R_t: float
    R_i: float
    G: float
    #: mutual escape speed sqrt(2 G (M_t + M_i)/(R_t + R_i))
    v_esc: float
    #: relative speed at contact
    v_contact: float
    #: relative speed at infinity sqrt(v_contact^2 - v_esc^2); nan for a bound orbit
    v_inf: float
    #: impact parameter sin(angle) at contact, in units of R_t + R_i
    b: float
    #: impact angle at contact, degrees (0 head-on)
    angle_deg: float
    #: time from the start to contact
    t_before: float
    #: separation of the centres at the start
    d_start: float
    #: relative speed at the start
    v_start: float
    #: specific energy of the relative orbit, v^2/2 - mu/r (energy per unit reduced mass)
    specific_energy: float
    #: total orbital energy in the COM frame, mu_red * specific_energy
    orbital_energy: float
    #: specific angular momentum |r x v| of the relative orbit
    specific_angular_momentum: float
    #: total orbital angular momentum in the COM frame, mu_red r x v (3-vector, along +z)
    angular_momentum: np.ndarray
    eccentricity: float
    #: periapsis distance q = h^2 / (mu (1 + e)) (0 for a head-on orbit)
    periapsis: float
    #: a = -mu / (2 eps): negative for hyperbolae, inf for the parabola
    semi_major_axis: float
    #: relative position and velocity at contact, in the same frame
    r_rel_contact: np.ndarray
    v_rel_contact: np.ndarray

    @property
    def M(self) -> float:
        return self.M_t + self.M_i

    @property
    def mu(self) -> float:
        """Gravitational parameter of the relative orbit, G (M_t + M_i)."""
        return self.G * (self.M_t + self.M_i)

    @property
    def reduced_mass(self) -> float:
        return self.M_t * self.M_i / (self.M_t + self.M_i)

    @property
    def r_rel(self) -> np.ndarray:
        """Relative position (impactor minus target) at the start."""
        return self.pos_impactor - self.pos_target

    @property
    def v_rel(self) -> np.ndarray:
        """Relative velocity (impactor minus target) at the start."""
        return self.vel_impactor - self.vel_target

    @property
    def bound(self) -> bool:
        return self.specific_energy < 0.0

    def summary(self) -> dict:
        keys = ("v_esc", "v_contact", "v_inf", "b", "angle_deg", "t_before", "d_start",
                "v_start", "specific_energy", "specific_angular_momentum", "eccentricity",
                "periapsis", "semi_major_axis")
        return {k: float(getattr(self, k)) for k in keys}


# ---------------------------------------------------------------------------
# Main entry
# ---------------------------------------------------------------------------

def _start_anomaly(which_start, start_value, *, d_c, sigma0, alpha, mu, sqrt_mu, eps, a, ecc):
    """(chi, dt, t_before): the universal anomaly and time from contact back to the start, from
    ``t_before`` or ``d_start`` (the one given), on the orbit through the contact state."""
    # --- the range of chi (backwards from contact) on which the bodies stay apart ---
    if eps < 0.0:
        # Kepler's equation at contact (Murray & Dermott 1999 ch. 2, in the form
        # e cos E = 1 - r/a, e sin E = r.v/sqrt(mu a)); E_c in (-pi, 0) before periapsis.
        E_c = math.atan2(sigma0 / math.sqrt(a), 1.0 - d_c / a)
        n_inv = math.sqrt(a**3 / mu)  # 1/mean motion
        M_c = E_c - ecc * math.sin(E_c)
        t_prev = n_inv * (2.0 * math.pi + 2.0 * M_c)  # from the previous contact
        chi_apo = math.sqrt(a) * (-math.pi - E_c)     # chi = sqrt(a) Delta E (ellipse)
        Q = a * (1.0 + ecc)
    else:
        t_prev = math.inf
        chi_apo = -math.inf
        Q = math.inf

    if which_start == "t_before":
        tb = _positive("t_before", start_value)
        if tb >= t_prev:
            raise ValueError(
                f"t_before must be < {t_prev!r} for this bound orbit (the time since the "
                f"previous contact); got {start_value!r}")
        # |chi| <= sqrt(mu) t / d_c since r >= d_c on the path (dt/dchi = r/sqrt(mu))
        lo = -sqrt_mu * tb / d_c
        fun = lambda c: _universal_time(c, d_c, sigma0, alpha, sqrt_mu) + tb  # noqa: E731
        chi = brentq(fun, lo, 0.0, xtol=1e-15 * abs(lo), rtol=4 * np.finfo(float).eps,
                     maxiter=500)
        dt = -tb
    else:
        ds = _finite("d_start", start_value)
        if not ds > d_c:
            raise ValueError(f"d_start must be > R_t + R_i = {d_c!r}, got {start_value!r}")
        if ds > Q:
            raise ValueError(
                f"d_start must be <= the apoapsis distance {Q!r} of this bound orbit "
                f"(and > R_t + R_i = {d_c!r}); got {start_value!r}")
        fun = lambda c: _universal_radius(c, d_c, sigma0, alpha) - ds  # noqa: E731
        if eps < 0.0:
            lo = chi_apo
            if fun(lo) < 0.0:  # ds == Q up to round-off
                chi = lo
            else:
                chi = None
        else:
            # r(chi) grows at least linearly going back on an unbound orbit; expand.
            lo = -(ds - d_c)
            while fun(lo) < 0.0:
                lo *= 2.0
            chi = None
        if chi is None:
            chi = brentq(fun, lo, 0.0, xtol=1e-15 * abs(lo), rtol=4 * np.finfo(float).eps,
                         maxiter=500)
        dt = _universal_time(chi, d_c, sigma0, alpha, sqrt_mu)
        tb = -dt
    return chi, dt, tb


def _contact_speed(v_esc, **speed):
    """(v_contact, specific orbital energy eps) from exactly one of ``v_contact``, ``v_inf`` or
    ``v_contact_over_vesc`` (eq. 3: v_contact^2 = v_inf^2 + v_esc^2 = v_esc^2 + 2 eps)."""
    which, value = _exactly_one(**speed)
    if which == "v_contact":
        vc = _positive("v_contact", value)
        k2 = (vc / v_esc) ** 2
        # snap round-off away from the parabola (v_contact = v_esc to ~1e-14)
        eps = 0.0 if abs(k2 - 1.0) < 1e-13 else 0.5 * (vc * vc - v_esc * v_esc)
    elif which == "v_inf":
        vi = _finite("v_inf", value)
        if vi < 0.0:
            raise ValueError(f"v_inf must be >= 0, got {value!r}")
        eps = 0.5 * vi * vi
        vc = math.sqrt(vi * vi + v_esc * v_esc)
    else:
        k = _positive("v_contact_over_vesc", value)
        eps = 0.5 * v_esc * v_esc * (k * k - 1.0)
        vc = k * v_esc
    if eps == 0.0:
        vc = v_esc
    return vc, eps


def _impact_angle(L_max, **angle):
    """(b, angle in degrees, sin, cos) of the impact angle at contact from exactly one of ``b``,
    ``angle_deg`` or ``L_orbit`` (= L_max b, L_max = mu_red d_c v_contact: a grazing contact)."""
    which, value = _exactly_one(**angle)
    if which == "L_orbit":  # L = mu_red |r x v| = mu_red d_c v_c sin(theta) at contact
        lo = _finite("L_orbit", value)
        if not 0.0 <= lo < L_max:
            raise ValueError(f"L_orbit={value!r}: allowed [0, {L_max!r}) for these bodies and speed "
                             "(a grazing contact carries the most)")
        which, value = "b", lo / L_max
    if which == "b":
        bb = _finite("b", value)
        if not 0.0 <= bb < 1.0:
            raise ValueError(f"b must be in [0, 1), got {value!r}")
        return bb, math.degrees(math.asin(bb)), bb, math.sqrt(1.0 - bb * bb)
    ang = _finite("angle_deg", value)
    if not 0.0 <= ang < 90.0:
        raise ValueError(f"angle_deg must be in [0, 90), got {value!r}")
    th = math.radians(ang)
    return math.sin(th), ang, math.sin(th), math.cos(th)


def impact_initial_conditions(M_t, M_i, R_t, R_i, *, v_contact=None, v_inf=None,
                              v_contact_over_vesc=None, b=None, angle_deg=None, L_orbit=None,
                              t_before=None, d_start=None, G) -> ImpactGeometry:
    """Start positions and velocities (COM frame) that make two spheres touch as asked.

    Parameters (any consistent units; ``G`` in the same units):
      M_t, M_i : masses (> 0); R_t, R_i : radii (> 0).
      Speed, exactly one of: ``v_contact`` (relative speed at contact, > 0), ``v_inf``
      (speed at infinity, >= 0; v_contact^2 = v_inf^2 + v_esc^2) or
      ``v_contact_over_vesc`` (> 0; v_esc of eq. (2)).  v_contact < v_esc is an elliptic
      (bound) encounter.
      Angle, exactly one of: ``b`` (sin of the impact angle, 0 <= b < 1),
      ``angle_deg`` (0 <= angle < 90) or ``L_orbit`` (the orbital angular momentum
      about the centre of mass, mu_red d_c v_contact b, which fixes b).
      Start, exactly one of: ``t_before`` (> 0, time before contact) or ``d_start``
      (initial separation of the centres, > R_t + R_i; for bound orbits <= apoapsis).

    Returns an :class:`ImpactGeometry`.  Raises ValueError naming the bad argument.
    See the module docstring for the equations and sources.
    """
    M_t = _positive("M_t", M_t)
    M_i = _positive("M_i", M_i)
    R_t = _positive("R_t", R_t)
    R_i = _positive("R_i", R_i)
    G = _positive("G", G)
    M = M_t + M_i
    mu = G * M
    sqrt_mu = math.sqrt(mu)
    d_c = R_t + R_i
    v_esc = math.sqrt(2.0 * mu / d_c)  # eq. (2)

    vc, eps = _contact_speed(v_esc, v_contact=v_contact, v_inf=v_inf, v_contact_over_vesc=v_contact_over_vesc)
    alpha = -2.0 * eps / mu  # 1/a
    bb, ang, sin_t, cos_t = _impact_angle(M_t * M_i / M * d_c * vc, b=b, angle_deg=angle_deg, L_orbit=L_orbit)
    which_start, start_value = _exactly_one(t_before=t_before, d_start=d_start)

    # --- contact state in the orbital plane (before the final rotation) ---
    # r along +x, approaching (v . r < 0), counter-clockwise so that h = x v_y > 0.
    r0_vec = np.array([d_c, 0.0, 0.0])
    v0_vec = vc * np.array([-cos_t, sin_t, 0.0])
    sigma0 = -d_c * vc * cos_t / sqrt_mu  # r0 . v0 / sqrt(mu) < 0

    # --- conic elements h, e, q, a (Murray & Dermott 1999 ch. 2; Battin 1999 ch. 3) ---
    h = d_c * vc * sin_t
    ecc = math.sqrt(max(0.0, 1.0 + 2.0 * eps * h * h / (mu * mu)))
    q = h * h / (mu * (1.0 + ecc))
    a = math.inf if eps == 0.0 else -mu / (2.0 * eps)

    chi, dt, tb = _start_anomaly(which_start, start_value, d_c=d_c, sigma0=sigma0, alpha=alpha, mu=mu,
                                 sqrt_mu=sqrt_mu, eps=eps, a=a, ecc=ecc)
    r_vec, v_vec = _propagate(r0_vec, v0_vec, chi, dt, alpha, sqrt_mu)

    # --- rotate the plane so that the start velocity points along -x ---
    vs = float(np.linalg.norm(v_vec))
    if h > 0.0:
        phi = math.pi - math.atan2(v_vec[1], v_vec[0])
    else:  # head-on (rectilinear; v may vanish at an apoapsis): r along +x, v along -x
        phi = -math.atan2(r_vec[1], r_vec[0])
    rot = _rot_z(phi)
    r_vec, v_vec = rot @ r_vec, rot @ v_vec
    r_c, v_c = rot @ r0_vec, rot @ v0_vec

    # --- centre-of-mass frame (Murray & Dermott 1999 ch. 2) ---
    f_t, f_i = -M_i / M, M_t / M
    mu_red = M_t * M_i / M
    L = mu_red * np.cross(r_vec, v_vec)

    return ImpactGeometry(
        pos_target=f_t * r_vec, vel_target=f_t * v_vec,
        pos_impactor=f_i * r_vec, vel_impactor=f_i * v_vec,
        M_t=M_t, M_i=M_i, R_t=R_t, R_i=R_i, G=G,
        v_esc=v_esc, v_contact=vc,
        v_inf=math.sqrt(2.0 * eps) if eps >= 0.0 else math.nan,
        b=bb, angle_deg=ang, t_before=tb, d_start=float(np.linalg.norm(r_vec)), v_start=vs,
        specific_energy=eps, orbital_energy=mu_red * eps,
        specific_angular_momentum=h, angular_momentum=L,
        eccentricity=ecc, periapsis=q, semi_major_axis=a,
        r_rel_contact=r_c, v_rel_contact=v_c,
    )


# ---------------------------------------------------------------------------
# Body spin
# ---------------------------------------------------------------------------

def add_spin(pos, vel, period=None, omega=None, axis=(0.0, 0.0, 1.0), centre=None, mass=None):
    """Velocities with a rigid rotation v += Omega x (x - centre) added (a body's spin).

    ``pos``, ``vel``: (N, 3) arrays.  Exactly one of ``period`` (> 0, rotation period) or
    ``omega`` (angular speed, rad per time unit; negative = retrograde about ``axis``).
    ``axis``: rotation axis (normalised here, must be non-zero).  ``centre``: the point
    the body spins about; by default the centre of mass of the particles, weighted by
    ``mass`` (per-particle masses; equal masses if None), so the spin adds no linear
    momentum.  Rigid-body kinematics v = Omega x r (Goldstein, Poole & Safko 2002,
    *Classical Mechanics*, 3rd ed., ch. 4); the added angular momentum about the centre
    is I . Omega with I the particles' inertia tensor (ibid. ch. 5).  Returns a new
    array; the inputs are not modified.
    """
    pos = np.asarray(pos, dtype=float)
    vel = np.asarray(vel, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"pos must have shape (N, 3), got {pos.shape}")
    if vel.shape != pos.shape:
        raise ValueError(f"vel must have the shape of pos {pos.shape}, got {vel.shape}")
    which, value = _exactly_one(period=period, omega=omega)
    if which == "period":
        w = 2.0 * math.pi / _positive("period", value)
    else:
        w = _finite("omega", value)
    ax = np.asarray(axis, dtype=float).reshape(-1)
    if ax.shape != (3,) or not np.all(np.isfinite(ax)) or not np.linalg.norm(ax) > 0.0:
        raise ValueError(f"axis must be a finite non-zero 3-vector, got {axis!r}")
    Omega = w * ax / np.linalg.norm(ax)
    if centre is None:
        if mass is None:
            c = pos.mean(axis=0)
        else:
            m = np.broadcast_to(np.asarray(mass, dtype=float), (pos.shape[0],))
            if not np.all(m >= 0.0) or not m.sum() > 0.0:
                raise ValueError("mass must be >= 0 with a positive sum")
            c = (m[:, None] * pos).sum(axis=0) / m.sum()
    else:
        c = np.asarray(centre, dtype=float).reshape(3)
    return vel + np.cross(Omega, pos - c)
