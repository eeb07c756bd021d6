"""Equations of state: ideal gas, Tillotson and tables (SESAME, ANEOS), plus host-side (numpy, SI) evaluation.

``evaluate``, ``temperature``, ``entropy``, ``vapour_fraction`` and ``energy_from_temperature``
run the *same* ``ti.func``\\ s the simulation kernels use, through cached host EOS objects
(one Tillotson per (low_density, hybrid_soundspeed) choice, one table EOS per material and
table folder): the SI input is converted to the PLANETARY internal units (M_earth, R_earth,
hour), the EOS is evaluated in the running backend's precision (f64 by default; with f32
expect ~1e-7 relative errors), and the result is converted back to SI.
"""
from __future__ import annotations

import numpy as np

from .base import EquationOfState
from .ideal_gas import IdealGas
from .materials import MATERIALS, TableMaterial, TillotsonMaterial, material, material_ids, names
from .mixture import Mixture, planetary_eos
from .tabulated import Tabulated
from .tillotson import Tillotson

__all__ = [
    "EquationOfState", "IdealGas", "Tillotson", "Tabulated", "Mixture", "planetary_eos",
    "TillotsonMaterial", "TableMaterial", "MATERIALS", "material", "material_ids", "names",
    "evaluate", "temperature", "entropy", "vapour_fraction", "cold_energy",
    "energy_from_temperature", "host_eos", "host_table",
]

_HOST: dict[tuple, EquationOfState] = {}


def _bound(key, make):
    eos = _HOST.get(key)
    if eos is None:
        from .. import backend
        from ..units import PLANETARY

        backend.current()  # ti.init once, if nobody did
        eos = make()
        eos.bind(PLANETARY)
        _HOST[key] = eos
    return eos


def host_eos(low_density: str = "tension", hybrid_soundspeed: str = "interpolate") -> Tillotson:
    """The cached all-material Tillotson object bound to PLANETARY units used by the
    host functions (created, with its Taichi fields, on first use)."""
    return _bound(("tillotson", low_density, hybrid_soundspeed),
                  lambda: Tillotson(material_ids("Tillotson"), low_density=low_density,
                                    hybrid_soundspeed=hybrid_soundspeed))


def host_table(material_name_or_id, tables: str | None = None) -> Tabulated:
    """The cached table EOS of one material (files in ``tables`` or WoMa's data folder), bound
    to PLANETARY units."""
    m = material(material_name_or_id)
    return _bound(("table", m.mat_id, tables), lambda: Tabulated([m], tables=tables))


def _run(mat, rho, u, low_density="tension", hybrid_soundspeed="interpolate", tables=None):
    m = material(mat)
    rho = np.asarray(rho, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    if not np.all(np.isfinite(rho)) or not np.all(np.isfinite(u)):
        raise ValueError("rho and u must be finite")
    if np.any(rho <= 0):
        raise ValueError("rho: allowed range is > 0 kg/m^3")
    if isinstance(m, TableMaterial):
        return host_table(m, tables).evaluate_si(m.mat_id, rho, u)
    return host_eos(low_density, hybrid_soundspeed).evaluate_si(m.mat_id, rho, u)


def evaluate(material_name_or_id, rho, u, low_density: str = "tension",
             hybrid_soundspeed: str = "interpolate", tables: str | None = None):
    """(P, c_s) in SI for density ``rho`` (kg/m^3, > 0) and specific internal energy ``u``
    (J/kg); arrays broadcast.  Returns (P in Pa, c_s in m/s).  ``low_density`` and
    ``hybrid_soundspeed`` apply to Tillotson materials, ``tables`` to tabulated ones."""
    out = _run(material_name_or_id, rho, u, low_density, hybrid_soundspeed, tables)
    return out["P"], out["c"]


def temperature(material_name_or_id, rho, u, tables: str | None = None):
    """Temperature in K: the table's, or for Tillotson (u - u_cold(rho))/C_V clipped at 0 (WoMa's rule)."""
    return _run(material_name_or_id, rho, u, tables=tables)["T"]


def entropy(material_name_or_id, rho, u, tables: str | None = None):
    """Specific entropy in J/(kg K) of a tabulated material."""
    if not isinstance(material(material_name_or_id), TableMaterial):
        raise ValueError(f"material={material_name_or_id!r}: entropy needs a tabulated material "
                         f"({', '.join(names('ANEOS') + names('SESAME'))})")
    return _run(material_name_or_id, rho, u, tables=tables)["s"]


def vapour_fraction(material_name_or_id, rho, u, tables: str | None = None):
    """Vapour mass fraction per state by the entropy lever rule on the table's dome
    (:mod:`taichi_sph.eos.tabulated`); None where the material's table has no dome."""
    out = _run(material_name_or_id, rho, u, tables=tables)
    return host_table(material_name_or_id, tables).tables[0].vapour_fraction(out["T"], out["s"])


def cold_energy(material_name_or_id, rho):
    """Tillotson cold-curve specific energy u_cold(rho) in J/kg (0 for rho <= rho0)."""
    m = material(material_name_or_id)
    if isinstance(m, TableMaterial):
        raise ValueError(f"material={material_name_or_id!r}: cold_energy is Tillotson's cold curve; for a "
                         "table use energy_from_temperature at its lowest temperature")
    rho = np.asarray(rho, dtype=np.float64)
    return _run(m, rho, np.zeros_like(rho))["u_cold"]


def energy_from_temperature(material_name_or_id, rho, T, tables: str | None = None):
    """Specific internal energy in J/kg at temperature T (K, >= 0): the table's u(rho, T), or
    for Tillotson u_cold(rho) + C_V T."""
    T = np.asarray(T, dtype=np.float64)
    if np.any(T < 0) or not np.all(np.isfinite(T)):
        raise ValueError("T: allowed range is finite and >= 0 K")
    m = material(material_name_or_id)
    if isinstance(m, TableMaterial):
        return host_table(m, tables).energy_si(m.mat_id, rho, T)
    return cold_energy(m, rho) + m.C_V * T
