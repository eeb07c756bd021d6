"""Tillotson (1962) equation of state, in the form of Melosh (1989, Impact Cratering,
Appendix II) as implemented by SWIFT, Phantom and the Reinhardt & Stadel library.

Notation (docs/physics.md section 6): ``eta = rho/rho0``, ``mu = eta - 1``, ``nu = 1/eta - 1``,
``omega = u/(E0 eta^2) + 1``.

* compressed (rho >= rho0) or cold expanded (rho < rho0, u < E_iv)  [Melosh 1989 eq. AII-4]
  ``P_c = (a + b/omega) rho u + A mu + B mu^2``
* hot expanded (rho < rho0, u > E_cv)  [Melosh 1989 eq. AII-5]
  ``P_e = a rho u + [b rho u/omega + A mu exp(-beta nu)] exp(-alpha nu^2)``
* hybrid (rho < rho0, E_iv <= u <= E_cv), linear in u  [Melosh 1989 eq. AII-6]
  ``P = [(u - E_iv) P_e + (E_cv - u) P_c] / (E_cv - E_iv)``

Sound speed.  In the compressed/cold and hot branches ``c^2 = (dP/drho)_u +
(P/rho^2)(dP/du)_rho`` is evaluated from the analytic partial derivatives of P_c and
P_e; this equals the closed forms c_c^2 and c_e^2 of docs/physics.md section 6 (checked by
the tests to 1e-12).  In the hybrid band two choices exist (``hybrid_soundspeed``):

* ``"interpolate"`` (default; docs/physics.md, SWIFT, Reinhardt & Stadel): the same linear
  interpolation in u applied to c^2.  c is continuous at E_iv and E_cv, but inside the
  band it is *not* the thermodynamic derivative of the interpolated P (the term
  ``(P/rho^2)(P_e - P_c)/(E_cv - E_iv)`` and the P vs P_x weights are missing).
* ``"exact"``: the thermodynamic c^2 of the interpolated P.  Consistent everywhere,
  but c jumps at E_iv and E_cv because P has a kink in u there.

Both are floored at ``c^2 >= A/rho0`` (SWIFT, Phantom, Reinhardt & Stadel).

Low density (``low_density``):

* ``"tension"`` (Benz et al. 1986; Phantom): no floor; P_c < 0 (tension) in the cold
  expanded state, so cold material below rho0 is pulled back together.
* ``"floor"`` (SWIFT): P is clipped to ``p_floor`` (default 0.01 Pa): no tension.  Where
  the clip acts P does not depend on (rho, u), so the thermodynamic c^2 is 0 and the
  sound speed is the floor sqrt(A/rho0).
* ``"cut"`` (Melosh 1989's suggestion, optional in Reinhardt & Stadel): P_c = 0 for
  eta < ``eta_cut`` (default 0.8), so there is tension only between eta_cut and 1 and P
  jumps to 0 at eta_cut; the hybrid band then interpolates between P_e and 0.
  (SWIFT's linear taper of P_c between eta 0.875 and 0.925 for water/ice is not
  implemented.)

Negative ``u`` (possible in SPH) is treated as ``u = 0`` and ``rho`` is clamped to at
least ``1e-12 rho0`` so no overflow or 0/0 can occur.  An id not bound to this object
gives NaN for P and c.

Temperature estimate (as in WoMa, Ruiz-Bonilla et al. 2021): ``T = (u - u_cold(rho))/C_V``
clipped at 0, with the cold curve ``u_cold`` the T = 0 isentrope
``du/drho = P(rho, u)/rho^2`` from ``u(rho0) = 0`` (docs/physics.md section 6).  Above rho0
the compressed branch applies; below rho0 the integrand is taken as max(P, 0) (WoMa's
P_min = 0: no tension in the cold curve), so ``u_cold = 0`` for ``rho <= rho0``.  The
curve is precomputed on the host (scipy RK45, rtol 1e-11) on a grid uniform in
l = ln(eta) for 1 <= eta <= ETA_TABLE_MAX; the ``ti.func`` interpolates
g = u_cold/l^2 linearly in l (g is smooth and tends to A/(2 rho0) at eta = 1, so the
relative accuracy is ~1e-6 everywhere) and extrapolates linearly beyond the table.
"""
# (no "from __future__ import annotations": Taichi kernels need real annotation objects)

import math

import numpy as np
import taichi as ti

from .base import PlanetaryEOS
from .materials import TillotsonMaterial, select

LOW_DENSITY_OPTIONS = ("tension", "floor", "cut")
HYBRID_SOUNDSPEED_OPTIONS = ("interpolate", "exact")

# Column layout of the per-slot parameter field (internal units).
_RHO0, _A, _B, _a, _b, _ALPHA, _BETA, _E0, _EIV, _ECV, _CV = range(11)
_NPAR = 11

#: Cold-curve table: eta from 1 to ETA_TABLE_MAX, N_TABLE points uniform in ln(eta).
ETA_TABLE_MAX = 16.0
N_TABLE = 1024
#: Lowest density used in the formulas, as a fraction of rho0 (avoids 1/eta overflow).
RHO_MIN_FRACTION = 1e-12


def compressed_pressure_si(m: TillotsonMaterial, rho, u):
    """P_c(rho, u) in Pa for rho in kg/m^3, u in J/kg (Melosh 1989 eq. AII-4).

    Host-side numpy form used only to build the cold curve (rho >= rho0, where every
    ``low_density`` option gives this branch).  The run-time EOS is the ``ti.func``.
    """
    eta = rho / m.rho0
    mu = eta - 1.0
    omega = u / (m.E0 * eta * eta) + 1.0
    return (m.a + m.b / omega) * rho * u + m.A * mu + m.B * mu * mu


def cold_curve_si(m: TillotsonMaterial, eta_max: float = ETA_TABLE_MAX, n: int = N_TABLE):
    """Cold specific energy u_cold (J/kg) on ``eta = exp(linspace(0, ln eta_max, n))``.

    Integrates du/deta = P_c(rho, u)/(rho0 eta^2) (i.e. du = P drho/rho^2, docs/physics.md
    section 6) from u(1) = 0 with scipy's RK45.  Returns (eta, u_cold, g) with
    g = u_cold/(ln eta)^2, the interpolated quantity.
    """
    from scipy.integrate import solve_ivp

    eta = np.exp(np.linspace(0.0, math.log(eta_max), n))

    def rhs(e, y):
        return [compressed_pressure_si(m, e * m.rho0, y[0]) / (m.rho0 * e * e)]

    sol = solve_ivp(rhs, (1.0, eta[-1]), [0.0], t_eval=eta, rtol=1e-11,
                    atol=1e-12 * m.E0, method="RK45")
    if not sol.success:  # pragma: no cover - smooth ODE
        raise RuntimeError(f"cold curve integration failed for {m.name}: {sol.message}")
    u = sol.y[0].copy()
    u[0] = 0.0
    # g = u_cold / (ln eta)^2 is smooth and finite at eta = 1 (u_cold ~ A mu^2/(2 rho0)
    # there), so linear interpolation of g keeps a uniform *relative* accuracy (~1e-6)
    # down to eta -> 1, where u_cold itself is quadratic.
    lneta = np.log(eta)
    g = np.empty_like(u)
    g[0] = m.A / (2.0 * m.rho0)
    g[1:] = u[1:] / lneta[1:] ** 2
    return eta, u, g


@ti.data_oriented
class Tillotson(PlanetaryEOS):
    """Tillotson EOS for the materials of one run (see module docstring).

    Parameters
    ----------
    materials : list of names or ids (see :mod:`taichi_sph.eos.materials`).
    low_density : "tension" | "floor" | "cut".
    hybrid_soundspeed : "interpolate" | "exact".
    eta_cut : rho/rho0 below which P_c = 0 with ``low_density="cut"``, in (0, 1).
    p_floor : Pa, the pressure floor with ``low_density="floor"``, > 0.
    """

    name = "tillotson"
    EXTRA = ("u_cold", "specific_energy")

    def __init__(self, materials, low_density: str = "tension", *,
                 hybrid_soundspeed: str = "interpolate", eta_cut: float = 0.8,
                 p_floor: float = 0.01):
        mats = select(materials, TillotsonMaterial)
        if low_density not in LOW_DENSITY_OPTIONS:
            raise ValueError(f"low_density={low_density!r}: allowed values are "
                             f"{', '.join(LOW_DENSITY_OPTIONS)}")
        if hybrid_soundspeed not in HYBRID_SOUNDSPEED_OPTIONS:
            raise ValueError(f"hybrid_soundspeed={hybrid_soundspeed!r}: allowed values are "
                             f"{', '.join(HYBRID_SOUNDSPEED_OPTIONS)}")
        if not 0.0 < eta_cut < 1.0:
            raise ValueError(f"eta_cut={eta_cut}: allowed range is (0, 1)")
        if not p_floor > 0.0:
            raise ValueError(f"p_floor={p_floor}: allowed range is > 0 Pa")
        self.materials: tuple[TillotsonMaterial, ...] = tuple(mats)
        self.material_ids: tuple[int, ...] = tuple(m.mat_id for m in mats)
        self.n_mat = len(mats)
        self.low_density = low_density
        self.hybrid_soundspeed = hybrid_soundspeed
        self.eta_cut = float(eta_cut)
        self.p_floor_si = float(p_floor)
        self.units = None
        self.par = None
        self.u_cold_table = None
        self._cold_si = {m.mat_id: cold_curve_si(m) for m in mats}
        self._dlneta = math.log(ETA_TABLE_MAX) / (N_TABLE - 1)

    # ------------------------------------------------------------------ host side
    def bind(self, units) -> None:
        """Convert the constants to ``units`` (a :class:`~taichi_sph.units.UnitSystem`) and
        store them in Taichi fields indexed by slot (position in ``material_ids``)."""
        from .. import backend

        real = backend.current().real
        if self.par is None:
            self.par = ti.field(real, shape=(self.n_mat, _NPAR))
            self.u_cold_table = ti.field(real, shape=(self.n_mat, N_TABLE))
        e_unit = units.specific_energy
        par = np.zeros((self.n_mat, _NPAR))
        tab = np.zeros((self.n_mat, N_TABLE))
        for k, m in enumerate(self.materials):
            par[k, _RHO0] = m.rho0 / units.density
            par[k, _A] = m.A / units.pressure
            par[k, _B] = m.B / units.pressure
            par[k, _a] = m.a
            par[k, _b] = m.b
            par[k, _ALPHA] = m.alpha
            par[k, _BETA] = m.beta
            par[k, _E0] = m.E0 / e_unit
            par[k, _EIV] = m.E_iv / e_unit
            par[k, _ECV] = m.E_cv / e_unit
            par[k, _CV] = m.C_V / e_unit  # internal specific energy per kelvin
            tab[k] = self._cold_si[m.mat_id][2] / e_unit
        dtype = backend.current().numpy_real
        self.par.from_numpy(par.astype(dtype))
        self.u_cold_table.from_numpy(tab.astype(dtype))
        self.p_floor = self.p_floor_si / units.pressure
        self.units = units

    def describe(self) -> dict:
        return {
            "name": self.name,
            "materials": [m.as_dict() for m in self.materials],
            "low_density": self.low_density,
            "eta_cut": self.eta_cut if self.low_density == "cut" else None,
            "p_floor_Pa": self.p_floor_si if self.low_density == "floor" else None,
            "hybrid_soundspeed": self.hybrid_soundspeed,
            "soundspeed_floor": "c^2 >= A/rho0",
            "temperature": "T = (u - u_cold(rho))/C_V, clipped at 0",
        }

    # ------------------------------------------------------------------ Taichi side
    @ti.func
    def _pressure_c2(self, rho_in, u_in, s):
        """(P, c^2 before the floor) for slot ``s`` in internal units."""
        rho0 = self.par[s, _RHO0]
        A = self.par[s, _A]
        B = self.par[s, _B]
        a = self.par[s, _a]
        b = self.par[s, _b]
        alpha = self.par[s, _ALPHA]
        beta = self.par[s, _BETA]
        E0 = self.par[s, _E0]
        E_iv = self.par[s, _EIV]
        E_cv = self.par[s, _ECV]

        rho = ti.max(rho_in, RHO_MIN_FRACTION * rho0)
        u = ti.max(u_in, 0.0)
        eta = rho / rho0
        mu = eta - 1.0
        nu = 1.0 / eta - 1.0
        omega = u / (E0 * eta * eta) + 1.0
        # d omega / d rho = -2 (omega - 1)/rho ; d omega / du = 1/(E0 eta^2)
        domega_drho = -2.0 * (omega - 1.0) / rho
        domega_du = 1.0 / (E0 * eta * eta)
        inv_rho2 = 1.0 / (rho * rho)

        # Compressed / cold expanded: P_c (Melosh 1989 eq. AII-4) and its partials.
        g = a + b / omega
        dg = -b / (omega * omega)  # dg/domega
        Pc = g * rho * u + A * mu + B * mu * mu
        dPc_drho = g * u + dg * domega_drho * rho * u + (A + 2.0 * B * mu) / rho0
        dPc_du = g * rho + dg * domega_du * rho * u
        if ti.static(self.low_density == "cut"):
            if eta < self.eta_cut:
                Pc = 0.0
                dPc_drho = 0.0
                dPc_du = 0.0
        cc2 = dPc_drho + Pc * inv_rho2 * dPc_du

        P = Pc
        c2 = cc2
        if eta < 1.0 and u > E_iv:
            # Hot expanded: P_e (Melosh 1989 eq. AII-5) and its partials.
            # X = b rho u/omega, Y = A mu exp(-beta nu), Z = exp(-alpha nu^2);
            # d nu/d rho = -1/(rho0 eta^2).
            dnu_drho = -1.0 / (rho0 * eta * eta)
            X = b * rho * u / omega
            dX_drho = b * u / omega - b * rho * u / (omega * omega) * domega_drho
            dX_du = b * rho / omega - b * rho * u / (omega * omega) * domega_du
            ebeta = ti.exp(-beta * nu)
            Y = A * mu * ebeta
            dY_drho = A * ebeta / rho0 - beta * Y * dnu_drho
            Z = ti.exp(-alpha * nu * nu)
            dZ_drho = -2.0 * alpha * nu * Z * dnu_drho
            Pe = a * rho * u + (X + Y) * Z
            dPe_drho = a * u + (dX_drho + dY_drho) * Z + (X + Y) * dZ_drho
            dPe_du = a * rho + dX_du * Z
            ce2 = dPe_drho + Pe * inv_rho2 * dPe_du
            if u >= E_cv:
                P = Pe
                c2 = ce2
            else:
                # Hybrid band (Melosh 1989 eq. AII-6).
                w = (u - E_iv) / (E_cv - E_iv)
                P = w * Pe + (1.0 - w) * Pc
                if ti.static(self.hybrid_soundspeed == "interpolate"):
                    c2 = w * ce2 + (1.0 - w) * cc2
                else:
                    dP_drho = w * dPe_drho + (1.0 - w) * dPc_drho
                    dP_du = w * dPe_du + (1.0 - w) * dPc_du + (Pe - Pc) / (E_cv - E_iv)
                    c2 = dP_drho + P * inv_rho2 * dP_du
        if ti.static(self.low_density == "floor"):
            if P < self.p_floor:
                P = self.p_floor
                c2 = 0.0
        return P, c2

    @ti.func
    def pressure_soundspeed(self, rho, u, mat):
        """(P, c_s) in internal units for density ``rho``, specific energy ``u`` and SWIFT
        material id ``mat``; NaN for an id not bound to this EOS."""
        s = self.slot(mat)
        sc = ti.max(s, 0)
        P, c2 = self._pressure_c2(rho, u, sc)
        c = ti.sqrt(ti.max(c2, self.par[sc, _A] / self.par[sc, _RHO0]))
        if s < 0:
            P = ti.math.nan
            c = ti.math.nan
        return P, c

    @ti.func
    def _u_cold(self, rho, s):
        """Cold specific energy (internal units) of slot ``s``: 0 for rho <= rho0, else
        linear interpolation in ln(eta) of the host-computed table."""
        eta = rho / self.par[s, _RHO0]
        uc = 0.0
        if eta > 1.0:
            l = ti.log(eta)
            f = l / self._dlneta
            i = ti.min(ti.cast(ti.floor(f), ti.i32), N_TABLE - 2)
            t = f - i
            g = (1.0 - t) * self.u_cold_table[s, i] + t * self.u_cold_table[s, i + 1]
            uc = g * l * l
        return uc

    @ti.func
    def cold_energy(self, rho, mat):
        """u_cold(rho) in internal units for material id ``mat`` (NaN if unknown)."""
        s = self.slot(mat)
        uc = self._u_cold(rho, ti.max(s, 0))
        if s < 0:
            uc = ti.math.nan
        return uc

    @ti.func
    def temperature(self, rho, u, mat):
        """T in kelvin: (u - u_cold(rho))/C_V clipped at 0 (NaN if ``mat`` unknown)."""
        s = self.slot(mat)
        sc = ti.max(s, 0)
        T = ti.max((u - self._u_cold(rho, sc)) / self.par[sc, _CV], 0.0)
        if s < 0:
            T = ti.math.nan
        return T

    @ti.func
    def energy_at_temperature(self, rho, T, mat):
        """u = u_cold(rho) + C_V T (internal units; T in kelvin), the inverse of :meth:`temperature`
        for T > 0 (NaN if ``mat`` unknown)."""
        return self.cold_energy(rho, mat) + self.par[ti.max(self.slot(mat), 0), _CV] * T

    @ti.func
    def extra(self, rho, u, mat):
        """The host evaluation's extra column: u_cold(rho)."""
        return self.cold_energy(rho, mat)
