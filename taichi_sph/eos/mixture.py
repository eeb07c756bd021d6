"""Runs that mix EOS families: each particle's material id picks its EOS.

:func:`planetary_eos` is the one entry the planetary scenes use: it splits a run's
materials by family (:func:`taichi_sph.eos.materials.family`) and returns the Tillotson
or tabulated EOS alone, or a :class:`Mixture` of both that dispatches every call on the
material id, as SWIFT's planetary EOS does on ``material_id / 100``.
"""
# (no "from __future__ import annotations": Taichi kernels need real annotation objects)

import taichi as ti

from .base import EquationOfState
from .materials import family, material as lookup_material


@ti.data_oriented
class Mixture(EquationOfState):
    """Several EOS objects over disjoint material ids; each ``ti.func`` goes to the part
    that knows the particle's id (NaN for an id none knows)."""

    name = "mixture"

    def __init__(self, parts):
        self.parts = tuple(parts)
        ids = [i for p in self.parts for i in p.material_ids]
        if len(set(ids)) != len(ids):
            raise ValueError(f"Mixture: material ids {sorted(ids)} appear in more than one part")
        self.material_ids = tuple(ids)

    def bind(self, units) -> None:
        for part in self.parts:
            part.bind(units)

    def describe(self) -> dict:
        return {"name": self.name, "parts": [p.describe() for p in self.parts]}

    @ti.func
    def slot(self, mat):
        s = -1
        for k in ti.static(range(len(self.parts))):
            if self.parts[k].slot(mat) >= 0:
                s = k
        return s

    @ti.func
    def pressure_soundspeed(self, rho, u, mat):
        P = ti.math.nan
        c = ti.math.nan
        for k in ti.static(range(len(self.parts))):
            if self.parts[k].slot(mat) >= 0:
                P, c = self.parts[k].pressure_soundspeed(rho, u, mat)
        return P, c

    @ti.func
    def temperature(self, rho, u, mat):
        return self._scalar(rho, u, mat, "temperature")

    @ti.func
    def energy_at_temperature(self, rho, T, mat):
        return self._scalar(rho, T, mat, "energy_at_temperature")

    @ti.func
    def _scalar(self, rho, x, mat, method: ti.template()):
        """The part's ``temperature(rho, x, mat)`` or ``energy_at_temperature(rho, x, mat)``."""
        out = ti.math.nan
        for k in ti.static(range(len(self.parts))):
            if self.parts[k].slot(mat) >= 0:
                if ti.static(method == "temperature"):
                    out = self.parts[k].temperature(rho, x, mat)
                else:
                    out = self.parts[k].energy_at_temperature(rho, x, mat)
        return out


def planetary_eos(materials, *, low_density: str = "tension", hybrid_soundspeed: str = "interpolate",
                  tables: str | None = None) -> EquationOfState:
    """The EOS for a run with these materials (names or ids): Tillotson for the Tillotson
    sets (``low_density``, ``hybrid_soundspeed``), tables for the SESAME/ANEOS ones
    (files in ``tables`` or WoMa's data folder), a :class:`Mixture` when both occur."""
    from .tabulated import Tabulated
    from .tillotson import Tillotson

    mats = [lookup_material(m) for m in materials]
    til = [m for m in mats if family(m) == "Tillotson"]
    tab = [m for m in mats if family(m) != "Tillotson"]
    parts = []
    if til:
        parts.append(Tillotson(til, low_density=low_density, hybrid_soundspeed=hybrid_soundspeed))
    if tab:
        parts.append(Tabulated(tab, tables=tables))
    if not parts:
        raise ValueError("materials: give at least one material name or id")
    return parts[0] if len(parts) == 1 else Mixture(parts)
