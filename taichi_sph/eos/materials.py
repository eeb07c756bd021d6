"""The material registry: SWIFT's material ids, the Tillotson parameters (SI) and the EOS tables.

Every Tillotson row of docs/physics.md section 6 is here, in SI units:
``rho0`` kg/m^3, ``A`` and ``B`` Pa, ``a``, ``b``, ``alpha``, ``beta`` dimensionless,
``E0``, ``E_iv``, ``E_cv`` J/kg, ``C_V`` J/(kg K).

Material ids
------------
SWIFT and WoMa number materials as ``type * 100 + index`` (SWIFT's
src/equation_of_state/planetary/equation_of_state.h): Tillotson 1xx, Hubbard &
MacFarlane (1980) 2xx, SESAME 3xx, ANEOS 4xx, and 9xx for custom materials.
The Tillotson sets SWIFT has carry exactly its ids, so SWIFT/WoMa initial
conditions and snapshots load unchanged; the sets SWIFT lacks take ids in the
private 9xx range:

=====  ================  ==================================================
id     name              parameter source
=====  ================  ==================================================
100    iron              Melosh (1989) Table AII.3, as in SWIFT/WoMa Til_iron
101    granite           Melosh (1989), as in SWIFT/WoMa Til_granite
102    water             SWIFT/WoMa Til_water
103    basalt            Benz & Asphaug (1999), as in SWIFT/WoMa Til_basalt
104    ice               Benz & Asphaug (1999) water ice, as SWIFT/WoMa Til_ice
900    dunite            Marinova et al. (2011) olivine/dunite (not in SWIFT)
901    iron_benz         Benz, Slattery & Cameron (1987) iron (not in SWIFT)
902    granite_benz      Benz, Slattery & Cameron (1986) granite (not in SWIFT)
300    SESAME_iron       SESAME 2140 (Lyon & Johnson 1992), WoMa's SESAME_iron_2140.txt
301    SESAME_basalt     SESAME 7530, WoMa's SESAME_basalt_7530.txt
302    SESAME_water      SESAME 7154, WoMa's SESAME_water_7154.txt
400    ANEOS_forsterite  Stewart et al. (2019), WoMa's ANEOS_forsterite_S19.txt
401    ANEOS_iron        Stewart (2020), WoMa's ANEOS_iron_S20.txt
402    ANEOS_Fe85Si15    Stewart (2020), WoMa's ANEOS_Fe85Si15_S20.txt
=====  ================  ==================================================

The tabulated materials (:class:`TableMaterial`) are evaluated by
:mod:`taichi_sph.eos.tabulated` from the table files of the same names; their names
are SWIFT's (case-insensitive; ``forsterite`` and ``Fe85Si15`` are accepted too).

:data:`SWIFT_MATERIALS` names every id SWIFT defines, also of the families
this code does not implement (HM80, SESAME, ANEOS), so that an IC using one
is refused with the material's name rather than run or drawn as something else.

alpha / beta convention
-----------------------
All rows use the Melosh (1989) convention for the hot expanded pressure,
``P_e = a rho u + [b rho u/omega + A mu exp(-beta nu)] exp(-alpha nu^2)``:
``alpha`` multiplies ``nu^2``, ``beta`` multiplies ``nu``.  Benz et al. (1986) print
``P_e`` with the roles of alpha and beta swapped (noted in the Reinhardt & Stadel
Tillotson library); for the Benz granite and iron alpha = beta = 5, so the swap is
immaterial there.  It matters only for ice and water (alpha = 10, beta = 5), whose
values are given here in the Melosh/SWIFT convention.

Heat capacities (docs/physics.md section 6, as used by WoMa): 449 iron, 790 granite and
basalt, 4186 water, 2093 ice J/(kg K).  docs/physics.md gives none for dunite: 790 J/(kg K),
the value used for the other silicates, is *assumed* here (measured olivine is nearer
800-1200 J/(kg K) between 300 K and its Dulong-Petit limit); temperatures of dunite are
therefore a rough estimate.
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class TillotsonMaterial:
    """One Tillotson parameter set, SI units (see module docstring)."""

    name: str
    mat_id: int
    rho0: float  # kg/m^3, reference density
    A: float  # Pa, bulk modulus term
    B: float  # Pa, nonlinear compression term
    a: float  # dimensionless
    b: float  # dimensionless
    alpha: float  # dimensionless, multiplies nu^2 (Melosh convention)
    beta: float  # dimensionless, multiplies nu (Melosh convention)
    E0: float  # J/kg
    E_iv: float  # J/kg, energy of incipient vaporisation
    E_cv: float  # J/kg, energy of complete vaporisation
    C_V: float  # J/(kg K), heat capacity for the temperature estimate
    source: str
    aliases: tuple[str, ...] = field(default=())

    def __post_init__(self):
        for key in ("rho0", "A", "E0", "C_V"):
            if not getattr(self, key) > 0:
                raise ValueError(f"{self.name}: {key} must be > 0")
        if not 0 < self.E_iv < self.E_cv:
            raise ValueError(f"{self.name}: need 0 < E_iv < E_cv")

    def as_dict(self) -> dict:
        return {
            k: getattr(self, k)
            for k in ("name", "mat_id", "rho0", "A", "B", "a", "b", "alpha", "beta",
                      "E0", "E_iv", "E_cv", "C_V", "source")
        }


@dataclass(frozen=True)
class TableMaterial:
    """A material whose EOS is a table in SWIFT/WoMa's planetary format (:mod:`.tabulated`)."""

    name: str
    mat_id: int
    family: str  # "ANEOS" or "SESAME"
    file: str  # the table's file name, as WoMa ships it in woma/data/
    source: str
    aliases: tuple[str, ...] = field(default=())

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("name", "mat_id", "family", "file", "source")}


_TABLE = (
    TillotsonMaterial("iron", 100, 7800.0, 1.28e11, 1.05e11, 0.5, 1.5, 5.0, 5.0,
                      9.5e6, 2.4e6, 8.67e6, 449.0,
                      "Melosh (1989) Impact Cratering, Table AII.3; SWIFT/WoMa Til_iron",
                      ("til_iron", "iron_melosh")),
    TillotsonMaterial("granite", 101, 2680.0, 1.8e10, 1.8e10, 0.5, 1.3, 5.0, 5.0,
                      1.6e7, 3.5e6, 1.8e7, 790.0,
                      "Melosh (1989) Impact Cratering, Table AII.3; SWIFT/WoMa Til_granite",
                      ("til_granite", "granite_melosh")),
    TillotsonMaterial("water", 102, 998.0, 2.18e9, 1.325e10, 0.7, 0.15, 10.0, 5.0,
                      7.0e6, 4.19e5, 2.69e6, 4186.0,
                      "SWIFT/WoMa Til_water", ("til_water",)),
    TillotsonMaterial("basalt", 103, 2700.0, 2.67e10, 2.67e10, 0.5, 1.5, 5.0, 5.0,
                      4.87e8, 4.72e6, 1.82e7, 790.0,
                      "Benz & Asphaug (1999) Icarus 142, 5, Table II; SWIFT/WoMa Til_basalt",
                      ("til_basalt",)),
    TillotsonMaterial("dunite", 900, 3500.0, 1.31e11, 4.9e10, 0.5, 1.4, 5.0, 5.0,
                      5.5e8, 4.5e6, 1.45e7, 790.0,
                      "Marinova, Aharonson & Asphaug (2011) Icarus 211, 960 (olivine/dunite); "
                      "C_V assumed (see module docstring)",
                      ("olivine", "til_dunite")),
    TillotsonMaterial("ice", 104, 917.0, 9.47e9, 9.47e9, 0.3, 0.1, 10.0, 5.0,
                      1.0e7, 7.73e5, 3.04e6, 2093.0,
                      "Benz & Asphaug (1999) Icarus 142, 5, Table II (water ice)",
                      ("water_ice", "til_ice")),
    TillotsonMaterial("iron_benz", 901, 7860.0, 1.279e11, 1.05e11, 0.5, 1.5, 5.0, 5.0,
                      9.5e6, 1.42e6, 8.45e6, 449.0,
                      "Benz, Slattery & Cameron (1987) Icarus 71, 30", ()),
    TillotsonMaterial("granite_benz", 902, 2700.0, 1.8e10, 1.8e10, 0.5, 1.3, 5.0, 5.0,
                      1.6e7, 3.5e6, 1.8e7, 790.0,
                      "Benz, Slattery & Cameron (1986) Icarus 66, 515", ()),
)

_TABULATED = (
    TableMaterial("SESAME_iron", 300, "SESAME", "SESAME_iron_2140.txt",
                  "SESAME 2140 iron (Lyon & Johnson 1992, LANL LA-UR-92-3407), SWIFT/WoMa format"),
    TableMaterial("SESAME_basalt", 301, "SESAME", "SESAME_basalt_7530.txt",
                  "SESAME 7530 basalt (Lyon & Johnson 1992), SWIFT/WoMa format"),
    TableMaterial("SESAME_water", 302, "SESAME", "SESAME_water_7154.txt",
                  "SESAME 7154 water (Lyon & Johnson 1992), SWIFT/WoMa format"),
    TableMaterial("ANEOS_forsterite", 400, "ANEOS", "ANEOS_forsterite_S19.txt",
                  "ANEOS forsterite, Stewart et al. (2019, 2020), SWIFT/WoMa format", ("forsterite",)),
    TableMaterial("ANEOS_iron", 401, "ANEOS", "ANEOS_iron_S20.txt",
                  "ANEOS iron, Stewart (2020), SWIFT/WoMa format", ()),
    TableMaterial("ANEOS_Fe85Si15", 402, "ANEOS", "ANEOS_Fe85Si15_S20.txt",
                  "ANEOS Fe85Si15, Stewart (2020), SWIFT/WoMa format", ("fe85si15",)),
)

#: Implemented materials by canonical name and by id (Tillotson sets, then tables).
MATERIALS: dict[str, TillotsonMaterial | TableMaterial] = {m.name: m for m in (*_TABLE, *_TABULATED)}
BY_ID: dict[int, TillotsonMaterial | TableMaterial] = {m.mat_id: m for m in (*_TABLE, *_TABULATED)}
_ALIASES: dict[str, TillotsonMaterial | TableMaterial] = {
    **{m.name.lower(): m for m in MATERIALS.values()},
    **{alias: m for m in MATERIALS.values() for alias in m.aliases},
}


#: Every material id SWIFT defines: id -> (SWIFT's name, EOS family, colour family).
SWIFT_MATERIALS: dict[int, tuple[str, str, str]] = {
    100: ("Til_iron", "Tillotson", "iron"), 101: ("Til_granite", "Tillotson", "rock"),
    102: ("Til_water", "Tillotson", "water"), 103: ("Til_basalt", "Tillotson", "rock"),
    104: ("Til_ice", "Tillotson", "water"),
    200: ("HM80_HHe", "HM80", "H-He"), 201: ("HM80_ice", "HM80", "water"), 202: ("HM80_rock", "HM80", "rock"),
    300: ("SESAME_iron", "SESAME", "iron"), 301: ("SESAME_basalt", "SESAME", "rock"),
    302: ("SESAME_water", "SESAME", "water"), 303: ("SS08_water", "SESAME", "water"),
    304: ("AQUA", "SESAME", "water"), 305: ("CMS19_H", "SESAME", "H-He"), 306: ("CMS19_He", "SESAME", "H-He"),
    307: ("CD21_HHe", "SESAME", "H-He"),
    400: ("ANEOS_forsterite", "ANEOS", "rock"), 401: ("ANEOS_iron", "ANEOS", "iron"),
    402: ("ANEOS_Fe85Si15", "ANEOS", "iron"),
}
#: Colour family of this code's own (9xx) materials.
_OWN_FAMILY = {900: "rock", 901: "iron", 902: "rock"}


def family(m) -> str:
    """EOS family of a material object: 'Tillotson', 'ANEOS' or 'SESAME'."""
    return m.family if isinstance(m, TableMaterial) else "Tillotson"


def describe_id(mat_id: int) -> str:
    """A material id in words: 'ANEOS forsterite (400)', 'Tillotson granite (101)', 'unknown id 7'."""
    mat_id = int(mat_id)
    if mat_id in BY_ID and not isinstance(BY_ID[mat_id], TableMaterial):
        return f"Tillotson {BY_ID[mat_id].name} ({mat_id})"
    if mat_id in SWIFT_MATERIALS:
        name, family, _ = SWIFT_MATERIALS[mat_id]
        return f"{family} {name.split('_', 1)[-1]} ({mat_id})"
    return f"unknown id {mat_id}"


def colour_family(mat_id: int) -> str | None:
    """'iron', 'rock', 'water' or 'H-He' for a known id (for pictures), else None."""
    mat_id = int(mat_id)
    if mat_id in SWIFT_MATERIALS:
        return SWIFT_MATERIALS[mat_id][2]
    return _OWN_FAMILY.get(mat_id)


def iron_ids() -> tuple[int, ...]:
    """Ids of iron (and iron-alloy) materials: the core material of the impact analysis."""
    return tuple(sorted(i for i in set(SWIFT_MATERIALS) | set(_OWN_FAMILY) if colour_family(i) == "iron"))


def check_implemented(ids, where: str) -> None:
    """ValueError naming each id that this code has no EOS for (with its family when SWIFT defines it)."""
    missing = sorted(set(int(i) for i in ids) - set(BY_ID))
    if missing:
        raise ValueError(f"{where}: MaterialIDs {', '.join(describe_id(i) for i in missing)}: no equation of state "
                         f"for them here (implemented: {_allowed()})")


def names(family_name: str | None = None) -> tuple[str, ...]:
    """Canonical names of the implemented materials (of one EOS family if given), registry order."""
    return tuple(m.name for m in MATERIALS.values() if family_name in (None, family(m)))


def material_ids(family_name: str | None = None) -> tuple[int, ...]:
    """Ids of the implemented materials (of one EOS family if given), registry order."""
    return tuple(m.mat_id for m in MATERIALS.values() if family_name in (None, family(m)))


def _allowed() -> str:
    return ", ".join(f"{m.name} ({m.mat_id})" for m in MATERIALS.values())


def material(name_or_id) -> TillotsonMaterial | TableMaterial:
    """Look a material up by name (case-insensitive, aliases such as ``Til_iron`` accepted),
    by integer id, or pass a material object through.

    Raises ValueError listing the allowed names and ids for anything unknown.
    """
    if isinstance(name_or_id, (TillotsonMaterial, TableMaterial)):
        return name_or_id
    if isinstance(name_or_id, bool):
        raise ValueError(f"material={name_or_id!r}: allowed materials are {_allowed()}")
    if isinstance(name_or_id, str):
        key = name_or_id.strip().lower()
        if key.lstrip("+-").isdigit():
            return material(int(key))
        if key in _ALIASES:
            return _ALIASES[key]
        raise ValueError(f"material={name_or_id!r}: allowed materials are {_allowed()}")
    try:
        as_int = int(name_or_id)
    except (TypeError, ValueError):
        raise ValueError(f"material={name_or_id!r}: allowed materials are {_allowed()}") from None
    if as_int != name_or_id or as_int not in BY_ID:
        raise ValueError(f"material={name_or_id!r}: allowed materials are {_allowed()}")
    return BY_ID[as_int]


def select(materials, kind) -> tuple:
    """The distinct materials (a name, id or object, or a list of them) as objects of class ``kind``
    (:class:`TillotsonMaterial` or :class:`TableMaterial`), in the order given; ValueError naming
    any of the other family."""
    if isinstance(materials, (str, int, TillotsonMaterial, TableMaterial)):
        materials = [materials]
    chosen = []
    for item in materials:
        m = material(item)
        if not isinstance(m, kind):
            what = "a Tillotson material" if isinstance(m, TillotsonMaterial) else f"a table ({m.family})"
            wanted = "a table" if kind is TableMaterial else "a Tillotson material"
            raise ValueError(f"materials: {m.name} ({m.mat_id}) is {what}, not {wanted} (mixed runs: "
                             "taichi_sph.eos.planetary_eos)")
        if m not in chosen:
            chosen.append(m)
    if not chosen:
        raise ValueError("materials: give at least one material name or id")
    return tuple(chosen)
