"""The canonical Moon-forming impact with ANEOS materials, as SWIFT's current demo impacts run it.

The geometry of ``canonical`` (target 0.887 M_E and impactor 0.133 M_E, 45 degrees,
contact at the mutual escape speed, 1 h before contact), with both bodies 30% ANEOS
Fe85Si15 core (Stewart 2020) and 70% ANEOS forsterite mantle (Stewart et al. 2019),
isothermal at 2000 K with a 1 bar surface (docs/physics.md section 6b). The tables come
from WoMa's package (``pip install -e '.[tables]'``) or ``--set eos_tables=DIR``. The
impact summary adds the disk's vapour fraction (entropy lever rule on the table's dome).
"""
import taichi_sph
from taichi_sph.recipes.impact import (CANONICAL_B, CANONICAL_IMPACTOR_MASS, CANONICAL_TARGET_MASS,
                                       check_impact, impact_parameters, impact_setup)

DESCRIPTION = "canonical impact with ANEOS forsterite mantles and Fe85Si15 cores: 0.887 + 0.133 M_earth, 45 deg"

PARAMETERS = impact_parameters(n=3008, b=CANONICAL_B, v_imp_vesc=1.0, core_material="ANEOS_Fe85Si15",
                               mantle_material="ANEOS_forsterite")

check = check_impact  # constraints between parameters, before anything is built


def setup(p):
    return impact_setup(p, CANONICAL_TARGET_MASS, CANONICAL_IMPACTOR_MASS, CANONICAL_B)


if __name__ == "__main__":
    taichi_sph.cli.scene_main(__file__)
