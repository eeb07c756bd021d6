"""The canonical Moon-forming impact (Canup & Asphaug 2001; Canup 2004; SWIFT's demo set-up, Kegerreis et al.).

Target 0.887 M_E and impactor 0.133 M_E, both 30% iron / 70% granite (Tillotson),
impact angle 45 degrees (b = sin 45), contact speed equal to the mutual escape
speed, starting 1 h before contact (docs/physics.md section 9).
"""
import math

import taichi_sph
from taichi_sph.recipes.impact import impact_parameters, impact_setup

DESCRIPTION = "canonical Canup-type impact: 0.887 + 0.133 M_earth, 45 degrees, v = v_esc"

B_DEFAULT = math.sin(math.radians(45.0))
PARAMETERS = impact_parameters(n=3008, b=B_DEFAULT, v_imp_vesc=1.0)

TARGET_MASS = 0.887  # M_earth
IMPACTOR_MASS = 0.133  # M_earth


def setup(p):
    return impact_setup(p, TARGET_MASS, IMPACTOR_MASS, B_DEFAULT)


if __name__ == "__main__":
    taichi_sph.cli.scene_main(__file__)
