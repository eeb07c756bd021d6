"""Hydrostatic two-layer (core + mantle) planet profiles and their particle placement.

Profile
-------
Hydrostatic equilibrium of a self-gravitating sphere,

    dP/dr = -G m(r) rho / r^2,     dm/dr = 4 pi r^2 rho,                      (1)

with the Tillotson or tabulated EOS (:func:`taichi_sph.eos.evaluate`, the simulation's
own ``ti.func``) and either an isothermal planet (Tillotson: ``u = u_cold(rho) + C_V T``,
the WoMa rule, Ruiz-Bonilla et al. 2021, MNRAS 500, 2861, section 2; a table: its own
u(rho, T), WoMa's "power=0" temperature profile) or a uniform specific internal energy.
Equations (1) are integrated inward from the surface (r = R, m = M, P = P_s, where the
surface density solves P(rho, u(rho)) = P_s: 0 for Tillotson layers, whose cold expanded
branch reaches it, and 1 bar for tables, whose pressures are >= 0 and, on an isotherm,
settle on the vapour pressure below the condensed density) and R is found by
shooting so that the mass runs out exactly at the centre, as in WoMa's layer
"L1/L2" shooting on the radius (Ruiz-Bonilla et al. 2021, section 2.2).

Rather than shoot on both R and the core radius R_c, (1) is written in the mass
coordinate ``x = (m/M)^(1/3)`` with ``s = r^3``:

    ds/dx = 9 M x^2 / (4 pi rho(P)),     dP/dx = -3 G M^2 x^5 / (4 pi s^(4/3)),  (2)

(substituting m = M x^3 into (1)).  The core/mantle boundary then sits exactly at
``x_c = core_fraction^(1/3)``: the core holds ``core_fraction`` of the mass by
construction, P is continuous across it and rho jumps, and R_c = s(x_c)^(1/3) follows;
only R is shot on (scipy's Brent root finder) for s(x = 0) = 0.  Fixed-step RK4
(``n_shells`` steps split between the layers in proportion to their range of x) runs
from the surface to the node x_1 next to the centre; the last, central ball of mass
M x_1^3 is closed at uniform density (s_ball = 3 M x_1^3/(4 pi rho), P(0) = P(x_1) +
(2 pi/3) G rho^2 r_1^2, the uniform-sphere result), which makes the shooting residual
smooth in R and puts the centre exactly at r = 0, m = 0.  rho(P) on each layer is the
inverse of the tabulated (monotonic) P(rho, u(rho)), 4000 points geometric in rho,
linear interpolation.  Convergence: radius to ~1e-9, central pressure ~1e-4 relative
at n_shells = 1000 (measured against 8000).

Particles
---------
:func:`place_particles` puts equal-mass particles on concentric shells (the SEAGen
idea, Kegerreis et al. 2019, MNRAS 487, 5029), each shell's points on a generalised
Fibonacci spiral (near-equal-area; Gonzalez 2010, Math. Geosci. 42, 49) with a
random rotation per shell.  See its docstring for the exact rule.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from ..units import G_SI

#: Tabulated density range of each layer: up to this many rho0 (the EOS cold-curve table).
_ETA_MAX = 16.0
_N_TABLE = 4000
#: Surface pressure (Pa) of a planet with a tabulated layer (1 bar).
TABLE_SURFACE_PRESSURE = 1e5
#: Largest relative dip of P(rho) along a layer's curve levelled as a flat phase transition.
PHASE_FLAT_RTOL = 1e-3


@dataclass
class PlanetProfile:
    """Radial profile, centre to surface, SI units.

    ``r`` (m), ``rho`` (kg/m^3), ``P`` (Pa), ``u`` (J/kg), ``m_enclosed`` (kg), ``T`` (K),
    ``material`` (SWIFT material id per node).  The core/mantle boundary node appears
    twice (same r, P, m; first with the core's then the mantle's rho, u, T, id).
    ``r[0] = 0`` and ``m_enclosed[0] = 0`` (central node from the central-ball closure).
    ``shooting_residual``: the relative volume mismatch of that closure at the root.
    """

    r: np.ndarray
    rho: np.ndarray
    P: np.ndarray
    u: np.ndarray
    m_enclosed: np.ndarray
    material: np.ndarray
    T: np.ndarray
    mass: float  # kg
    radius: float  # m
    core_radius: float  # m (0 without core)
    core_fraction: float
    core_material: int
    mantle_material: int
    temperature_K: float | None = None
    specific_energy: float | None = None
    shooting_residual: float = 0.0

    @property
    def central_density(self) -> float:
        return float(self.rho[0])

    @property
    def central_pressure(self) -> float:
        return float(self.P[0])

    @property
    def surface_density(self) -> float:
        return float(self.rho[-1])

    @property
    def core_mass(self) -> float:
        return self.core_fraction * self.mass

    def layer_slices(self) -> list[tuple[int, slice]]:
        """[(material id, slice of the arrays)], centre outward, one per layer."""
        ids = self.material
        cut = np.nonzero(ids[1:] != ids[:-1])[0]
        edges = [0, *(cut + 1).tolist(), len(ids)]
        return [(int(ids[a]), slice(a, b)) for a, b in zip(edges[:-1], edges[1:])]

    def summary(self) -> dict:
        from ..units import M_EARTH, R_EARTH

        return {
            "mass_M_earth": self.mass / M_EARTH,
            "radius_R_earth": self.radius / R_EARTH,
            "core_radius_R_earth": self.core_radius / R_EARTH,
            "core_fraction": self.core_fraction,
            "central_density_kg_m3": self.central_density,
            "central_pressure_GPa": self.central_pressure / 1e9,
            "surface_density_kg_m3": self.surface_density,
            "core_material": self.core_material,
            "mantle_material": self.mantle_material,
            "temperature_K": self.temperature_K,
            "specific_energy_J_kg": self.specific_energy,
        }


class _LayerEOS:
    """rho(P), u(rho) and T(rho) of one layer along its isotherm / uniform-u curve."""

    def __init__(self, mat, temperature_K, specific_energy, P_surface=0.0, tables=None):
        from ..eos import TableMaterial, energy_from_temperature, evaluate, host_table, material

        self.m = material(mat)
        self.T_K = temperature_K
        self.u_const = specific_energy
        self.tables = tables

        def u_of(rho):
            if temperature_K is not None:
                return energy_from_temperature(self.m, rho, np.full_like(rho, temperature_K), tables=tables)
            return np.full_like(rho, specific_energy)

        self._u_of = u_of
        if isinstance(self.m, TableMaterial):
            table = host_table(self.m, tables).tables[0]
            self.rho0 = table.reference_density()
            rho_max = min(_ETA_MAX * self.rho0, float(table.rho[-1]))
        else:
            self.rho0 = self.m.rho0
            rho_max = _ETA_MAX * self.rho0
        rho0 = self.rho0
        # Coarse pass: locate the surface density, where P = P_surface.
        rho = np.geomspace(0.05 * rho0, rho_max, 1200)
        P, _ = evaluate(self.m, rho, u_of(rho), tables=tables)
        P = P - P_surface
        if P[-1] <= 0:
            raise ValueError(f"{self.m.name}: P <= {P_surface:g} Pa up to {rho_max:.4g} kg/m^3; "
                             "no hydrostatic state")
        nonpos = np.nonzero(P <= 0)[0]
        if len(nonpos) == 0:
            what = (f"temperature_K={temperature_K}" if temperature_K is not None
                    else f"specific_energy={specific_energy}")
            raise ValueError(
                f"{what}: {self.m.name} has P > {P_surface:g} Pa down to 0.05 rho0 (vapour, no surface "
                f"there); use a lower temperature/energy")
        i0 = nonpos[-1]
        from scipy.optimize import brentq

        def p_scalar(x):
            r = np.array([x])
            return float(evaluate(self.m, r, u_of(r), tables=tables)[0][0]) - P_surface

        self.rho_surface = brentq(p_scalar, rho[i0], rho[i0 + 1], xtol=1e-12 * rho0, rtol=1e-14)
        # Fine pass from the surface density up.
        rho = np.geomspace(self.rho_surface, rho_max, _N_TABLE)
        u = u_of(rho)
        P, _ = evaluate(self.m, rho, u, tables=tables)
        P[0] = P_surface
        # A table's phase transitions are flat in P (a Maxwell construction or WoMa's
        # monotonic P), where interpolating off its temperature nodes leaves wiggles of
        # ~1e-4 relative: those are levelled (P's running maximum) and the flat points
        # dropped, so rho jumps at that pressure.  A larger decrease is an error.
        rising = np.maximum.accumulate(P)
        if np.any(rising - P > PHASE_FLAT_RTOL * rising):
            raise ValueError(f"{self.m.name}: P(rho) not increasing along the chosen "
                             "temperature/energy curve; no unique hydrostatic profile")
        keep = np.concatenate(([True], np.diff(rising) > 0))
        rho, P = rho[keep], rising[keep]
        self.rho_tab = rho
        self.P_tab = P
        self._P_list = P.tolist()
        self._rho_list = rho.tolist()
        self.P_max = float(P[-1])

    def rho_of_P(self, P: float) -> float:
        """Scalar linear interpolation (fast path for the RK4 loop); clamps at the ends."""
        Pl = self._P_list
        if P <= Pl[0]:
            return self._rho_list[0]
        i = bisect.bisect_right(Pl, P)
        if i >= len(Pl):
            return self._rho_list[-1]
        p0, p1 = Pl[i - 1], Pl[i]
        r0, r1 = self._rho_list[i - 1], self._rho_list[i]
        return r0 + (r1 - r0) * (P - p0) / (p1 - p0)

    def rho_of_P_array(self, P):
        return np.interp(P, self.P_tab, self.rho_tab)

    def u_of(self, rho):
        return self._u_of(np.asarray(rho, dtype=np.float64))


def _check_positive(name, value, allowed="> 0"):
    if value is None or not np.isfinite(value) or not value > 0:
        raise ValueError(f"{name}={value!r}: allowed range is {allowed}")


def hydrostatic_profile(mass_kg: float, core_fraction: float, core_material="iron",
                        mantle_material="granite", temperature_K: float | None = None,
                        specific_energy: float | None = None,
                        n_shells: int = 1000, tables: str | None = None) -> PlanetProfile:
    """Hydrostatic two-layer planet (see module docstring).

    Parameters
    ----------
    mass_kg : total mass, kg, > 0.
    core_fraction : core mass / total mass, in [0, 1) (0: single-layer planet).
    core_material, mantle_material : material names or ids (Tillotson or tabulated).
    temperature_K : isothermal planet at this T (K, > 0); or
    specific_energy : uniform specific internal energy (J/kg, > 0).  Exactly one of the two.
    n_shells : RK4 steps / output nodes (besides the duplicated boundary), in [100, 200000].
    tables : folder of the EOS tables (default: WoMa's data folder).
    """
    from ..eos import TableMaterial, material

    _check_positive("mass_kg", mass_kg, "> 0 kg")
    if core_fraction is None or not np.isfinite(core_fraction) or not 0.0 <= core_fraction < 1.0:
        raise ValueError(f"core_fraction={core_fraction!r}: allowed range is [0, 1)")
    if (temperature_K is None) == (specific_energy is None):
        raise ValueError("give exactly one of temperature_K (K, > 0) or specific_energy "
                         "(J/kg, > 0)")
    if temperature_K is not None:
        _check_positive("temperature_K", temperature_K, "> 0 K")
    else:
        _check_positive("specific_energy", specific_energy, "> 0 J/kg")
    if isinstance(n_shells, bool) or int(n_shells) != n_shells or not 100 <= n_shells <= 200000:
        raise ValueError(f"n_shells={n_shells!r}: allowed range is integers in [100, 200000]")
    n_shells = int(n_shells)
    core_m = material(core_material)
    mantle_m = material(mantle_material)
    M = float(mass_kg)
    fc = float(core_fraction)

    P_s = TABLE_SURFACE_PRESSURE if isinstance(mantle_m, TableMaterial) else 0.0
    mantle = _LayerEOS(mantle_m, temperature_K, specific_energy, P_s, tables)
    core = _LayerEOS(core_m, temperature_K, specific_energy, P_s, tables) if fc > 0 else None

    layers = _layers(mantle, core, fc, n_shells)
    # the uncompressed volume sum(M_layer/rho0) brackets the radius (module docstring)
    V0 = (fc * M / core.rho0 if fc > 0 else 0.0) + (1 - fc) * M / mantle.rho0
    residual, nodes = _shoot_radius(layers, M, P_s, V0)
    return _profile_from_nodes(nodes, residual, M, fc, core_m, mantle_m, temperature_K, specific_energy, tables)


def _layers(mantle, core, fc, n_shells):
    """The layers from the surface inward: (eos, x_top, x_bottom, RK4 steps), the steps split in
    proportion to each layer's range of x = (m/M)^(1/3)."""
    if core is None:
        return [(mantle, 1.0, 0.0, n_shells)]
    x_c = fc ** (1.0 / 3.0)
    n_core = min(max(20, int(round(n_shells * x_c))), n_shells - 20)
    return [(mantle, 1.0, x_c, n_shells - n_core), (core, x_c, 0.0, n_core)]


def _integrate_inward(R, layers, M, P_s, record=False):
    """RK4 of eq. (2) from x = 1 (s = R^3, P = P_s) down to the first node x_1 = |h|
    above the centre, then closes with the central ball (see below).

    Residual (dimensionless, continuous and increasing in R):
    ``(s(x_1) - s_ball)/R^3`` with ``s_ball = 3 M x_1^3/(4 pi rho(P(x_1)))`` the r^3
    that the remaining mass M x_1^3 needs at uniform density; if s reaches 0 at some
    x* > x_1 first, ``-3 M x*^3/(4 pi rho)/R^3``.  At the root the central node is
    r = 0, m = 0, with the uniform-sphere pressure P(0) = P(x_1) + (2 pi/3) G rho^2 r_1^2
    (error O(x_1^4), far below the RK4 error).  ``layers``: (eos, x_top, x_bottom, steps) from the
    surface inward; ``P_s``: the surface pressure.  Returns (residual, nodes or None).
    """
    K1 = 9.0 * M / (4.0 * math.pi)  # ds/dx = K1 x^2 / rho        (eq. 2)
    K2 = 3.0 * G_SI * M * M / (4.0 * math.pi)  # dP/dx = -K2 x^5 / s^(4/3)   (eq. 2)
    s = R ** 3
    P = P_s
    nodes = []
    R3 = R ** 3
    for li, (eos, xa, xb, nsteps) in enumerate(layers):
        h = (xb - xa) / nsteps  # negative
        rho_of = eos.rho_of_P
        innermost = li == len(layers) - 1
        if record:
            nodes.append((eos, xa, s, P))
        for k in range(nsteps - 1 if innermost else nsteps):
            x = xa + k * h
            rho1 = rho_of(P)
            k1s = K1 * x * x / rho1
            k1p = -K2 * x ** 5 / s ** (4.0 / 3.0)
            xm = x + 0.5 * h
            s2 = s + 0.5 * h * k1s
            p2 = P + 0.5 * h * k1p
            ok = s2 > 0
            if ok:
                k2s = K1 * xm * xm / rho_of(p2)
                k2p = -K2 * xm ** 5 / s2 ** (4.0 / 3.0)
                s3 = s + 0.5 * h * k2s
                p3 = P + 0.5 * h * k2p
                ok = s3 > 0
            if ok:
                k3s = K1 * xm * xm / rho_of(p3)
                k3p = -K2 * xm ** 5 / s3 ** (4.0 / 3.0)
                s4 = s + h * k3s
                p4 = P + h * k3p
                ok = s4 > 0
            if ok:
                xe = x + h
                k4s = K1 * xe * xe / rho_of(p4)
                k4p = -K2 * xe ** 5 / s4 ** (4.0 / 3.0)
                s_new = s + h / 6.0 * (k1s + 2 * k2s + 2 * k3s + k4s)
                ok = s_new > 0
            if not ok:
                # s reaches 0 inside this step: linear estimate of x* from the step start.
                x_star = max(x - s / k1s, 0.0)
                return -3.0 * M * x_star ** 3 / (4.0 * math.pi * rho1) / R3, None
            P = P + h / 6.0 * (k1p + 2 * k2p + 2 * k3p + k4p)
            s = s_new
            if record:
                nodes.append((eos, x + h, s, P))
    # Central ball of mass M x_1^3 (x_1 = the last node reached).
    x1 = xb - h
    rho1 = layers[-1][0].rho_of_P(P)
    s_ball = 3.0 * M * x1 ** 3 / (4.0 * math.pi * rho1)
    if record:
        P0 = P + (2.0 * math.pi / 3.0) * G_SI * rho1 * rho1 * s ** (2.0 / 3.0)
        nodes.append((layers[-1][0], 0.0, 0.0, P0))
    return (s - s_ball) / R3, nodes


def _shoot_radius(layers, M, P_s, V0):
    """The radius R at which the mass runs out exactly at the centre (Brent's method on the residual
    of :func:`_integrate_inward`), bracketed around the uncompressed radius of volume ``V0``
    (always compressed, so the true R is smaller; thermal expansion can make it larger).
    Returns (residual, nodes) at the root."""
    from scipy.optimize import brentq

    R0 = (3.0 * V0 / (4.0 * math.pi)) ** (1.0 / 3.0)

    def residual_at(R):
        return _integrate_inward(R, layers, M, P_s)[0]

    def widen(R, factor, sign, side):  # until the residual has the sign of that side of the root
        for _ in range(40):
            if sign * residual_at(R) > 0:
                return R
            R *= factor
        raise RuntimeError(f"hydrostatic_profile: could not bracket the radius from {side}")  # pragma: no cover

    lo, hi = widen(0.6 * R0, 0.7, -1, "below"), widen(1.5 * R0, 1.4, 1, "above")
    R = brentq(residual_at, lo, hi, xtol=1e-13 * R0, rtol=1e-15, maxiter=200)
    residual, nodes = _integrate_inward(R, layers, M, P_s, record=True)
    if nodes is None or abs(residual) > 1e-9:  # pragma: no cover - smooth residual
        raise RuntimeError(f"hydrostatic_profile: shooting did not converge ({residual})")
    return residual, nodes


def _profile_from_nodes(nodes, residual, M, fc, core_m, mantle_m, temperature_K, specific_energy, tables):
    """The :class:`PlanetProfile` of the integration's nodes (surface -> centre): each node's rho, u,
    T and material from its layer's EOS."""
    from ..eos import temperature as eos_temperature

    x_c = fc ** (1.0 / 3.0)
    nodes = nodes[::-1]  # centre -> surface
    x = np.array([nd[1] for nd in nodes])
    s = np.array([nd[2] for nd in nodes])
    P = np.array([nd[3] for nd in nodes])
    eos_of = [nd[0] for nd in nodes]
    r = np.cbrt(np.maximum(s, 0.0))
    rho = np.empty_like(P)
    u = np.empty_like(P)
    T = np.empty_like(P)
    mat = np.empty(len(P), dtype=np.int32)
    for eos in {id(e): e for e in eos_of}.values():
        sel = np.array([e is eos for e in eos_of])
        rho[sel] = eos.rho_of_P_array(P[sel])
        u[sel] = eos.u_of(rho[sel])
        T[sel] = eos_temperature(eos.m, rho[sel], u[sel], tables=tables)
        mat[sel] = eos.m.mat_id
        if P[sel].max() > eos.P_max:
            raise ValueError(
                f"mass_kg={M!r}: the pressure in the {eos.m.name} layer "
                f"({P[sel].max():.3g} Pa) exceeds the EOS range ({eos.rho_tab[-1]:.4g} kg/m^3); "
                "allowed masses are those whose layers stay below that compression")
    m_enc = M * x ** 3
    m_enc[-1] = M
    core_radius = float(r[mat == core_m.mat_id].max()) if fc > 0 else 0.0
    if fc > 0 and core_m.mat_id == mantle_m.mat_id:
        core_radius = float(np.cbrt(s[np.argmin(np.abs(x - x_c))]))
    return PlanetProfile(
        r=r, rho=rho, P=P, u=u, m_enclosed=m_enc, material=mat, T=T, mass=M,
        radius=float(r[-1]), core_radius=core_radius, core_fraction=fc,
        core_material=core_m.mat_id, mantle_material=mantle_m.mat_id,
        temperature_K=None if temperature_K is None else float(temperature_K),
        specific_energy=None if specific_energy is None else float(specific_energy),
        shooting_residual=float(residual),
    )


# ---------------------------------------------------------------------------- particles
def _fibonacci_sphere(n: int) -> np.ndarray:
    """n near-equal-area unit vectors on a generalised (golden-angle) spiral:
    z_k = 1 - (2k + 1)/n, phi_k = k pi (3 - sqrt 5) (Gonzalez 2010, Math. Geosci. 42, 49)."""
    k = np.arange(n)
    z = 1.0 - (2.0 * k + 1.0) / n
    rxy = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([rxy * np.cos(phi), rxy * np.sin(phi), z], axis=1)


def place_particles(profile: PlanetProfile, n: int, seed: int = 0) -> dict:
    """Equal-mass particles on concentric shells following ``profile``.

    Rule (after SEAGen, Kegerreis et al. 2019, MNRAS 487, 5029):

    1. Particle mass ``m_p = M/n``; local spacing ``d(r) = (m_p/rho(r))^(1/3)``.
    2. Each layer (core, mantle) is cut into ``k = max(1, round(tau))`` shells, where
       ``tau = integral dr/d(r)`` over the layer, with edges at equal steps of tau, so
       shell thickness is ~ d and no shell straddles the core/mantle boundary.
    3. The cumulative count at every edge is ``N(<r_edge) = round(m(r_edge)/m_p)``
       (at the core boundary ``round(core_fraction n)``, at the surface exactly ``n``);
       shell j holds ``N_j - N_{j-1}`` particles.  Hence exactly ``n`` particles of
       mass ``M/n``, and ``|m_p N(<r_edge) - m(r_edge)| <= m_p/2`` at every edge.
    4. A shell's particles sit at the radius that halves its mass,
       ``m(r_sh) = (m_in + m_out)/2``, on a Fibonacci spiral with a random rotation
       (``seed``); they take the profile's rho, u, T at r_sh and their layer's id.

    Interpolation is in the profile's mass coordinate x = (m/M)^(1/3), nearly linear in r.

    Returns dict of numpy arrays: ``pos`` (n, 3) m, ``mass`` (n,) kg, ``rho`` kg/m^3,
    ``u`` J/kg, ``T`` K, ``material`` (int32 ids), plus ``shell_edges`` (m),
    ``shell_radius`` (m), ``shell_count`` (particles per shell) and ``particle_mass``.
    """
    if isinstance(n, bool) or int(n) != n or n < 100:
        raise ValueError(f"n={n!r}: allowed range is integers >= 100")
    if not isinstance(profile, PlanetProfile):
        raise ValueError("profile: must be a PlanetProfile from hydrostatic_profile()")
    n = int(n)
    M = profile.mass
    m_p = M / n
    rng = np.random.default_rng(seed)
    x_all = np.cbrt(profile.m_enclosed / M)

    edges_r, counts, r_sh, x_sh, sl_of_shell = [], [], [], [], []
    n_done = 0
    for mat_id, sl in profile.layer_slices():
        r = profile.r[sl].copy()
        x = x_all[sl]
        rho = profile.rho[sl]
        f = np.cbrt(rho / m_p)  # 1/d(r)
        tau = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(r))])
        k = max(1, int(round(tau[-1])))
        tau_edges = np.linspace(0.0, tau[-1], k + 1)
        xe = np.interp(tau_edges, tau, x)
        xe[0], xe[-1] = x[0], x[-1]
        re = np.interp(xe, x, r)
        n_edge = np.rint(M * xe ** 3 / m_p).astype(np.int64)
        n_edge[0] = n_done
        if sl.stop == len(profile.r):
            n_edge[-1] = n
        cnt = np.diff(n_edge)
        xm = np.cbrt(0.5 * (xe[1:] ** 3 + xe[:-1] ** 3))
        if not edges_r:
            edges_r.append(re[0])
        edges_r.extend(re[1:].tolist())
        counts.extend(cnt.tolist())
        x_sh.extend(xm.tolist())
        r_sh.extend(np.interp(xm, x, r).tolist())
        sl_of_shell.extend([(mat_id, sl)] * k)
        n_done = int(n_edge[-1])

    counts = np.asarray(counts, dtype=np.int64)
    if np.any(counts < 0) or counts.sum() != n:  # pragma: no cover - rounding is monotone
        raise RuntimeError("place_particles: inconsistent shell counts")
    pos = np.empty((n, 3))
    rho = np.empty(n)
    u = np.empty(n)
    T = np.empty(n)
    mat = np.empty(n, dtype=np.int32)
    from scipy.spatial.transform import Rotation

    rots = Rotation.random(len(counts), random_state=rng).as_matrix()
    i = 0
    for j, c in enumerate(counts):
        if c == 0:
            continue
        mat_id, sl = sl_of_shell[j]
        pts = _fibonacci_sphere(int(c)) @ rots[j].T
        pos[i:i + c] = r_sh[j] * pts
        xs = x_sh[j]
        xl = x_all[sl]
        rho[i:i + c] = np.interp(xs, xl, profile.rho[sl])
        u[i:i + c] = np.interp(xs, xl, profile.u[sl])
        T[i:i + c] = np.interp(xs, xl, profile.T[sl])
        mat[i:i + c] = mat_id
        i += c
    return {
        "pos": pos,
        "mass": np.full(n, m_p),
        "rho": rho,
        "u": u,
        "T": T,
        "material": mat,
        "shell_edges": np.asarray(edges_r),
        "shell_radius": np.asarray(r_sh),
        "shell_count": counts,
        "particle_mass": m_p,
    }
