"""Stiff and extreme cases (issue: stability): each completes with no NaN and energy error under 5%,
or stops with the clear diagnostic, and this test asserts which."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
from stability_cases import run_case  # noqa: E402

COMPLETES = ["toro_strong_shock", "toro_123_near_vacuum", "granite_tension_tension", "granite_tension_floor",
             "granite_tension_cut", "iron_vacuum", "iron_granite_contrast_3", "iron_granite_contrast_1e4",
             "impact_head_on_40kms", "impact_grazing_b0.9", "ejecta_to_1000_R_E"]


@pytest.mark.parametrize("case", COMPLETES)
def test_case_completes_with_bounded_energy_error(case):
    rec = run_case(case, scale=0.1 if case.startswith("impact") else 0.3)
    assert rec["completed"], rec["failure"]
    assert rec["finite"]
    assert rec["energy_error"] < 0.05, rec


def test_ejecta_far_away_is_capped_not_costly():
    rec = run_case("ejecta_to_1000_R_E", scale=0.3)
    assert rec["completed"] and rec["n_at_h_max"] >= 1


def test_timestep_collapse_stops_naming_the_particle(tmp_path):
    rec = run_case("timestep_collapse", scale=0.3, out=tmp_path)
    assert not rec["completed"]
    msg = rec["failure"]
    assert "fell below the floor" in msg and "particle" in msg and "criterion" in msg
    for key in ("'x'", "'h'", "'rho'", "'u'"):
        assert key in msg
    assert (tmp_path / "snapshot_0000.hdf5").exists()  # the last good snapshot is kept


def test_nan_stops_within_one_step(tmp_path):
    rec = run_case("nan_in_state", scale=0.3, out=tmp_path)
    assert not rec["completed"]
    assert "u of particle 7" in rec["failure"] and "finite" in rec["failure"]
    assert rec["steps"] == 0
