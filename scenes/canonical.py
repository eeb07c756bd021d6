"""The canonical Moon-forming impact (Canup & Asphaug 2001; Canup 2004; SWIFT's demo set-up, Kegerreis et al.).

Target 0.887 M_E and impactor 0.133 M_E, both 30% iron / 70% granite (Tillotson),
impact angle 45 degrees (b = sin 45), contact speed equal to the mutual escape
speed, starting 1 h before contact (docs/physics.md section 9).
"""
import taichi_sph
from taichi_sph.recipes.impact import (CANONICAL_B, CANONICAL_IMPACTOR_MASS, CANONICAL_TARGET_MASS,
                                       check_impact, impact_parameters, impact_setup)

DESCRIPTION = "canonical Canup-type impact: 0.887 + 0.133 M_earth, 45 degrees, v = v_esc"

PARAMETERS = impact_parameters(n=3008, b=CANONICAL_B, v_imp_vesc=1.0)

check = check_impact  # constraints between parameters, before anything is built


def setup(p):
    return impact_setup(p, CANONICAL_TARGET_MASS, CANONICAL_IMPACTOR_MASS, CANONICAL_B)


if __name__ == "__main__":
    taichi_sph.cli.scene_main(__file__)
