"""tools/planet_radius_rules.py on the constructed post-impact set of test_impact_analysis (a uniform
1 M_E, 1 R_E ball with a ring at 3 R_E and a one-lunar-mass clump at 5 R_E in circular orbits): every
ruler finds the ball's radius and the same 1.5-lunar-mass disk; the command line's bad input."""
import math

import numpy as np
import pytest
from test_impact_analysis import LUNAR, build_scene
from test_mass_ratio_study import _tool

from taichi_sph.units import PLANETARY

rules = _tool("planet_radius_rules")


def test_every_ruler_finds_the_ball_and_the_same_disk():
    pos, vel, mass, mat, org, groups = build_scene()
    rho = np.full(len(mass), 1.0 / (4.0 / 3.0 * math.pi))  # the ball's density: 1 M_E in a 1 R_E sphere
    particles = {"Coordinates": pos, "Velocities": vel, "Masses": mass, "Densities": rho,
                 "MaterialIDs": mat, "Origins": org}
    out = rules.measure(particles, PLANETARY)
    assert set(out) == {"sph", "r90", "nn32"}
    assert out["sph"]["planet_radius_earth"] == pytest.approx(1.0, abs=0.01)
    assert out["r90"]["planet_radius_earth"] == pytest.approx(1.0, abs=0.02)
    # the nearest-neighbour volumes of surface particles reach outside the ball: a few per cent large
    assert 1.0 < out["nn32"]["planet_radius_earth"] < 1.1
    for r in out.values():
        assert r["planet_mass_earth"] == pytest.approx(1.0, rel=1e-3)
        assert r["disk_mass_lunar"] == pytest.approx(1.5, rel=1e-6)
        assert r["disk_mass_lunar_periapsis"] == pytest.approx(1.5, rel=1e-6)
    assert np.isclose(mass[groups["ring"]].sum() + mass[groups["clump"]].sum(), 1.5 * LUNAR)


def test_nearest_neighbour_density_of_a_lattice():
    g = np.arange(10, dtype=float)
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    centre = np.all((pos >= 3) & (pos <= 6), axis=1)  # far enough from the faces for 32 neighbours
    rho = rules.nearest_neighbour_density(pos, np.ones(len(pos)))
    # unit spacing: the shells at 1, sqrt 2, sqrt 3 and 2 hold 6 + 12 + 8 + 6 = 32 neighbours
    assert rho[centre] == pytest.approx(32 / (4 / 3 * math.pi * 2.0**3), rel=1e-12)


def test_command_line_bad_input(tmp_path, capsys):
    assert rules.main([str(tmp_path / "none.hdf5")]) == 2
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.hdf5"
    bad.write_text("not hdf5")
    assert rules.main([str(bad)]) == 2
