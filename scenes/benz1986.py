"""The Moon-forming impact of the seed paper (Benz 1986; Benz, Slattery & Cameron 1986, Icarus 66, 515).

A proto-Earth with an iron core and granite mantle is hit by a differentiated
impactor of ``mass_ratio`` times its mass. Both bodies are hydrostatic Tillotson
planets (30% iron by mass, isothermal at 2000 K: molten, as most of the seed's
runs started), settled before the impact and cached.

What the seed does not state and this scene assumes (docs/physics.md section 9):
the target has one Earth mass (the series models the proto-Earth at about the
present mass); the bodies start 1 h before contact on the two-body orbit with
zero speed at infinity (Cameron 1997, paper VI: runs "started with zero velocity
at infinity"), i.e. a contact speed equal to the mutual escape speed; the impact
parameter is b = 0.7 (a grazing impact carrying about the Earth-Moon angular
momentum). The seed's resolution was 3,008 equal-mass particles with fixed h; the
default here is the same 3,008, with variable h. At t_end the summary's ``impact`` block gives
the seed's outcome: disk mass, its iron fraction and impactor share, escaping mass,
bound angular momentum, and the largest bound clump.
"""
import taichi_sph
from taichi_sph.recipes.impact import check_impact, impact_parameters, impact_setup
from taichi_sph.params import Param

B_DEFAULT = 0.7  # a grazing impact with about the Earth-Moon angular momentum (docstring)
DESCRIPTION = "the seed's giant impact: proto-Earth hit by a differentiated impactor (Benz 1986)"

PARAMETERS = [
    Param("mass_ratio", 0.14, "impactor mass / target mass", low=0.01, high=1.0),
    Param("target_mass", 1.0, "proto-Earth mass", unit="M_earth", low=0.01, high=10.0),
    *impact_parameters(n=3008, b=B_DEFAULT, v_imp_vesc=1.0),
]

check = check_impact  # constraints between parameters, before anything is built


def setup(p):
    return impact_setup(p, p["target_mass"], p["mass_ratio"] * p["target_mass"], B_DEFAULT)


if __name__ == "__main__":
    taichi_sph.cli.scene_main(__file__)
