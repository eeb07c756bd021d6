"""Unit systems and unit-carrying parameter values.

Kernels work in *internal units* chosen per scene so that values stay near 1
(f32 must work): hydro test problems are dimensionless; planetary problems use
Earth mass, Earth radius and the hour (then G = 19.98, v unit 1.770 km/s,
rho unit 2.31e4 kg/m^3, P unit 7.23e10 Pa). SI appears only at the boundary
(parameters, EOS tables, snapshots' unit attributes).

Parsing of values such as ``24h``, ``9.3km/s`` or ``0.89M_earth`` is done by
pint, with the astronomical units below added to its registry.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import pint

G_SI = 6.67430e-11  # m^3 kg^-1 s^-2, CODATA 2018
M_EARTH = 5.9724e24  # kg (NASA Earth fact sheet; docs/physics.md section 9)
R_EARTH = 6.3710e6  # m, mean radius
M_MOON = 7.342e22  # kg
L_EM = 3.5e34  # kg m^2/s, angular momentum of the Earth-Moon system (docs/physics.md section 9)


@lru_cache(maxsize=1)
def registry() -> pint.UnitRegistry:
    """pint registry with Earth and Moon units (``M_earth``, ``R_earth``, ``M_moon``, ``L_EM``)."""
    ureg = pint.UnitRegistry()
    ureg.define(f"M_earth = {M_EARTH} * kilogram = M_E = earth_mass")
    ureg.define(f"R_earth = {R_EARTH} * meter = R_E = earth_radius")
    ureg.define(f"M_moon = {M_MOON} * kilogram = M_L = lunar_mass")
    ureg.define(f"L_EM = {L_EM} * kilogram * meter ** 2 / second")
    return ureg


def parse_quantity(text: str | float | int, unit: str | None) -> float:
    """A value in ``unit`` from a number (already in ``unit``) or a string with any compatible unit.

    ``unit`` None or "" means dimensionless: only plain numbers are accepted.
    Raises ValueError with a readable message.
    """
    if isinstance(text, (int, float)):
        return float(text)
    ureg = registry()
    try:
        q = ureg.Quantity(str(text).strip())
    except Exception as exc:  # pint raises several unrelated types
        raise ValueError(f"cannot read {text!r} as a number or quantity ({exc})") from None
    if not isinstance(q, pint.Quantity) or q.dimensionless:
        return float(q.magnitude if isinstance(q, pint.Quantity) else q)
    if not unit:
        raise ValueError(f"{text!r} has a unit but this parameter is dimensionless")
    try:
        return float(q.to(unit).magnitude)
    except pint.DimensionalityError:
        raise ValueError(f"{text!r} cannot be converted to {unit}") from None


@dataclass(frozen=True)
class UnitSystem:
    """Internal units: one length, mass and time in SI. ``dimensionless`` systems are all 1."""

    name: str
    length_m: float
    mass_kg: float
    time_s: float

    @property
    def velocity(self) -> float:
        return self.length_m / self.time_s

    @property
    def density(self) -> float:
        return self.mass_kg / self.length_m**3

    @property
    def specific_energy(self) -> float:
        return self.velocity**2

    @property
    def pressure(self) -> float:
        return self.mass_kg / (self.length_m * self.time_s**2)

    @property
    def energy(self) -> float:
        return self.mass_kg * self.velocity**2

    @property
    def angular_momentum(self) -> float:
        return self.mass_kg * self.length_m * self.velocity

    @property
    def G(self) -> float:
        """Newton's constant in these units."""
        return G_SI * self.mass_kg * self.time_s**2 / self.length_m**3

    def cgs(self) -> dict[str, float]:
        """SWIFT's ``Units`` group: cgs value of one internal unit (U_M, U_L, U_t, U_I, U_T)."""
        return {
            "Unit mass in cgs (U_M)": self.mass_kg * 1e3,
            "Unit length in cgs (U_L)": self.length_m * 1e2,
            "Unit time in cgs (U_t)": self.time_s,
            "Unit current in cgs (U_I)": 1.0,
            "Unit temperature in cgs (U_T)": 1.0,
        }


#: Code units of the dimensionless hydro tests (G = 1 is set by the scene when it needs gravity).
DIMENSIONLESS = UnitSystem("dimensionless", 1.0, 1.0, 1.0)
#: Earth mass, Earth radius, hour.
PLANETARY = UnitSystem("planetary (M_earth, R_earth, hour)", R_EARTH, M_EARTH, 3600.0)
