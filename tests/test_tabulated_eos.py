"""Tabulated EOS (SESAME/ANEOS tables in SWIFT/WoMa's format): exact at the table's nodes, WoMa's
values off the grid where the table is smooth, clamping counted, mixed-family runs, the vapour
fraction, and an ANEOS planet's profile against WoMa's own (tests/data, tools/woma_reference.py)."""
from pathlib import Path

import numpy as np
import pytest
import taichi as ti

from taichi_sph import backend, eos
from taichi_sph.eos.materials import material, names
from taichi_sph.eos.tabulated import Tabulated, TableNotFound, load_table, read_table, table_path, woma_data_dir
from taichi_sph.units import PLANETARY

pytestmark = pytest.mark.skipif(woma_data_dir() is None, reason="the SESAME/ANEOS tables come with WoMa: "
                                "pip install -e '.[tables]' (CI installs it with the test extra)")
TABLES = names("ANEOS") + names("SESAME")
REFERENCE = Path(__file__).parent / "data" / "woma_profile_aneos.npz"
#: Exact-at-the-nodes tolerance: f64 round-off; in f32 (the EOS kernels run in the backend's precision)
#: log u rounds to ~1e-7, which on the tables' nearly flat u(T) steps moves a node's values by up to ~3e-3.
EXACT = 1e-12 if backend.current().precision == "f64" else 5e-3


def _table(name):
    return load_table(str(table_path(material(name))))


def _strictly_rising(t, i, j):
    """Nodes whose u rises on both sides along T (the prepared table's flat steps are not nodes of u),
    in f32 by more than its resolution (1e-4 relative: SESAME's cold u(T) is flatter than that)."""
    step = np.diff(np.log(t.u), axis=1)
    least = 0.0 if backend.current().precision == "f64" else 1e-4
    return (step[i, np.minimum(j, step.shape[1] - 1)] > least) & (step[i, np.maximum(j - 1, 0)] > least)


@pytest.mark.parametrize("name", TABLES)
def test_exact_at_the_tables_nodes(name):
    t = _table(name)
    nr, nt = t.shape
    I, J = np.meshgrid(np.arange(1, nr - 1, max(1, nr // 40)), np.arange(1, nt - 1, max(1, nt // 30)), indexing="ij")
    I, J = I.ravel(), J.ravel()
    ok = _strictly_rising(t, I, J)
    assert ok.sum() > 100
    I, J = I[ok], J[ok]
    out = eos.host_table(name).evaluate_si(material(name).mat_id, t.rho[I], t.u[I, J])
    np.testing.assert_allclose(out["P"], t.P[I, J], rtol=EXACT, atol=1e-9 * t.P.max())
    np.testing.assert_allclose(out["c"], t.c[I, J], rtol=EXACT)
    np.testing.assert_allclose(out["T"], t.T[J], rtol=EXACT)
    np.testing.assert_allclose(out["s"], t.s[I, J], rtol=EXACT, atol=EXACT * np.abs(t.s).max())
    np.testing.assert_allclose(eos.energy_from_temperature(name, t.rho[I], t.T[J]), t.u[I, J], rtol=EXACT)


def test_preparation_matches_the_file_where_it_changes_nothing(tmp_path):
    t = _table("ANEOS_forsterite")
    raw = np.array(open(t.path).read().split("\n", 14)[-1].split(), dtype=float)  # after the 12 comments, date, dims
    nr, nt = t.shape
    rows = raw[nr + nt:].reshape(nt, nr, 4)
    assert np.array_equal(raw[:nr], t.rho) and np.array_equal(raw[nr:nr + nt], t.T)
    same = rows[:, :, 1].T == t.P
    assert same.mean() > 0.99 and t.prepared < 0.01 * 4 * nr * nt


@pytest.mark.parametrize("name", ["ANEOS_forsterite", "ANEOS_Fe85Si15"])
def test_off_grid_values_agree_with_woma_where_the_table_is_smooth(name):
    """WoMa's T(rho, u) and P(rho, T) (Ruiz-Bonilla et al. 2021) as the independent reference.  (WoMa's
    own P(rho, u), ``P_u_rho``, is not used: in WoMa 1.5 it reads the density row below the one it
    interpolates in, so even at the nodes it misses the table's P, e.g. 3.80e9 for 4.55e9 Pa.)"""
    import woma
    import woma.eos.sesame as ws
    from woma.misc import glob_vars as gv

    woma.load_eos_tables([name])
    t = _table(name)
    rng = np.random.default_rng(3)
    rho = np.exp(rng.uniform(np.log(300.0), np.log(2.0e4), 300))
    u = np.exp(rng.uniform(np.log(1e5), np.log(3e7), 300))
    P, _ = eos.evaluate(name, rho, u)
    T = eos.temperature(name, rho, u)
    T_w = np.array([ws.T_u_rho(uu, r, gv.Di_mat_id[name]) for r, uu in zip(rho, u)])
    P_w = np.array([ws.P_T_rho(tt, r, gv.Di_mat_id[name]) for r, tt in zip(rho, T_w)])
    # smooth: over the 4 x 4 table nodes around the state P within a factor 1.5 and the steps of
    # log u along T within a factor 3 of each other (no latent heat), and P > 1 MPa
    i = np.clip(np.searchsorted(t.rho, rho) - 1, 1, t.shape[0] - 3)
    j = np.clip(np.searchsorted(t.T, T_w) - 1, 1, t.shape[1] - 3)
    block = np.array([t.P[a - 1:a + 3, b - 1:b + 3] for a, b in zip(i, j)])
    steps = np.array([np.diff(np.log(t.u[a - 1:a + 3, b - 1:b + 3]), axis=1) for a, b in zip(i, j)])
    smooth = ((block.max((1, 2)) < 1.5 * block.min((1, 2))) & (steps.max((1, 2)) < 3 * steps.min((1, 2)))
              & (P_w > 1e6))
    assert smooth.sum() > 50
    np.testing.assert_allclose(P[smooth], P_w[smooth], rtol=0.01)
    np.testing.assert_allclose(T[smooth], T_w[smooth], rtol=0.01)


def test_states_outside_the_table_are_clamped_and_counted():
    tab = Tabulated(["ANEOS_forsterite"])
    tab.bind(PLANETARY)
    t = tab.tables[0]
    rho = np.array([t.rho[-1] * 10, 3000.0, 3000.0, 3000.0])
    u = np.array([1e6, 1e-9, 1e12, 1e6])
    out = tab.evaluate_si(400, rho, u)
    counts = tab.clamp_counts()
    assert counts["rho_high"] >= 1 and counts["u_low"] >= 1 and counts["u_high"] >= 1 and counts["rho_low"] == 0
    assert np.all(np.isfinite(out["P"])) and np.all(out["c"] > 0)
    assert out["T"][1] <= t.T[1] * 1.0001 and out["T"][2] >= 0.999 * t.T[-1]  # the coldest and hottest states
    assert tab.describe()["clamped"] == counts


def test_mixed_families_each_particle_uses_its_own_materials_eos():
    mix = eos.planetary_eos(["granite", "ANEOS_Fe85Si15"])
    assert isinstance(mix, eos.Mixture) and set(mix.material_ids) == {101, 402}
    mix.bind(PLANETARY)
    rho = np.array([2700.0, 8000.0, 2500.0, 9000.0]) / PLANETARY.density
    u = np.array([1e6, 2e6, 5e6, 1e5]) / PLANETARY.specific_energy
    mat = np.array([101, 402, 101, 402], dtype=np.int32)
    out = np.zeros((4, 2))

    @ti.kernel
    def run(rho: ti.types.ndarray(), u: ti.types.ndarray(), mat: ti.types.ndarray(), out: ti.types.ndarray()):
        for i in range(rho.shape[0]):
            P, c = mix.pressure_soundspeed(rho[i], u[i], mat[i])
            out[i, 0] = P
            out[i, 1] = c

    run(rho, u, mat, out)
    for k, m in enumerate(mat):
        P, c = eos.evaluate(int(m), rho[k] * PLANETARY.density, u[k] * PLANETARY.specific_energy)
        np.testing.assert_allclose(out[k, 0] * PLANETARY.pressure, P, rtol=EXACT)
        np.testing.assert_allclose(out[k, 1] * PLANETARY.velocity, c, rtol=EXACT)
    with pytest.raises(ValueError, match="Tillotson material, not a table"):
        Tabulated(["granite"])
    with pytest.raises(ValueError, match=r"is a table \(ANEOS\), not a Tillotson material"):
        eos.Tillotson(["ANEOS_forsterite"])


def test_vapour_fraction_by_the_lever_rule_on_the_dome():
    t = _table("ANEOS_forsterite")
    d = t.dome
    assert d is not None and 4000 < d["T_crit"] < 8000  # forsterite's critical point: ~5000-6500 K
    k = len(d["T"]) // 2
    T = np.full(3, d["T"][k])
    s = np.array([d["s_l"][k], d["s_v"][k], 0.25 * d["s_l"][k] + 0.75 * d["s_v"][k]])
    np.testing.assert_allclose(t.vapour_fraction(T, s), [0.0, 1.0, 0.75], atol=1e-12)
    hot = t.vapour_fraction([2 * d["T_crit"]] * 2, [d["s_crit"] * 1.1, d["s_crit"] * 0.9])
    np.testing.assert_array_equal(hot, [1.0, 0.0])
    # through the EOS: a state inside the dome, halfway in specific volume, is half vapour
    rho_l, rho_v = d["rho_l"][k], d["rho_v"][k]
    rho = 1.0 / (0.5 / rho_l + 0.5 / rho_v)
    u = eos.energy_from_temperature("ANEOS_forsterite", rho, d["T"][k])
    assert 0.3 < float(eos.vapour_fraction("ANEOS_forsterite", rho, u)) < 0.7
    assert _table("SESAME_water").dome is None or _table("SESAME_water").dome["T_crit"] > 300


def test_missing_table_or_bad_file_is_a_one_line_error(tmp_path):
    with pytest.raises(TableNotFound, match=r"ANEOS_forsterite_S19.txt.*pip install -e '.\[tables\]'.*eos_tables=DIR"):
        table_path(material("ANEOS_forsterite"), str(tmp_path))
    bad = tmp_path / "bad.txt"
    bad.write_text("# header\n20220714\n3 2\n1 2 3\n1 2\n0 0 0\n")
    with pytest.raises(ValueError, match="not a SWIFT/WoMa planetary table"):
        read_table(bad)


def test_aneos_profile_matches_woma():
    """0.887 M_E, 30% Fe85Si15 / 70% forsterite, isothermal 2000 K, 1 bar: radius within 2% of WoMa's
    (measured 0.05%), interior density within 2% (away from the core boundary and the surface)."""
    from taichi_sph.ic.planet_profile import hydrostatic_profile

    ref = np.load(REFERENCE)
    prof = hydrostatic_profile(float(ref["mass_kg"]), float(ref["core_fraction"]), "ANEOS_Fe85Si15",
                               "ANEOS_forsterite", temperature_K=float(ref["temperature_K"]))
    assert abs(prof.radius / float(ref["radius"]) - 1) < 0.02
    assert abs(prof.core_radius / float(ref["core_radius"]) - 1) < 0.02
    R, Rc = float(ref["radius"]), float(ref["core_radius"])
    r = np.linspace(0.02, 0.95, 200) * R
    r = r[np.abs(r - Rc) > 0.03 * R]
    order = np.argsort(ref["r"])
    rho_w = np.interp(r, ref["r"][order], ref["rho"][order])
    mantle = prof.material == 400
    core = ~mantle
    rho_t = np.where(r < Rc, np.interp(r, prof.r[core], prof.rho[core]), np.interp(r, prof.r[mantle], prof.rho[mantle]))
    np.testing.assert_allclose(rho_t, rho_w, rtol=0.02)
    assert prof.surface_density == pytest.approx(float(ref["rho"][order][-1]), rel=0.02)


def test_canonical_aneos_runs_and_its_snapshot_runs_as_an_ic_file(tmp_path):
    """The ANEOS impact end to end at a small N: settled ANEOS bodies, conservation, the vapour
    fraction in the summary, the table's clamp counts; its snapshot (SWIFT layout, ids 400/402)
    then runs as an ``ic_file`` with the same EOS."""
    import taichi_sph as ts

    sim = ts.Simulation.from_scene("canonical_aneos", n=900, t_end=0.5, n_snapshots=1, progress=False)
    summary = sim.run(out=tmp_path / "impact")
    assert summary["status"] == "completed"
    assert summary["conservation"]["energy"] < 0.01 and summary["conservation"]["angular_momentum"] < 1e-3
    assert set(np.unique(sim.particles()["mat"])) == {400, 402}
    assert summary["eos"]["name"] == "tabulated" and set(summary["eos"]["clamped"]) == {
        "rho_low", "rho_high", "u_low", "u_high"}
    impact = summary["impact"]
    assert 0.0 <= impact["disk_vapour_fraction"] <= 1.0 or impact["n_disk"] == 0
    assert impact["disk_vapour_coverage"] == pytest.approx(1.0) or impact["n_disk"] == 0
    run = ts.Simulation.from_scene("ic_file", ic=str(tmp_path / "impact" / "snapshot_0001.hdf5"), t_end=0.05,
                                   n_snapshots=1, progress=False).run(out=tmp_path / "again")
    assert run["status"] == "completed" and run["eos"]["name"] == "tabulated"


def test_plot_tool_draws_a_table(tmp_path, load_tool):
    out = load_tool("plot_eos").plot_table("SESAME_basalt", tmp_path / "basalt.png", n=60)
    assert out.exists() and out.stat().st_size > 10_000


def test_settled_aneos_planet_matches_woma(load_tool):
    """The settled SPH body (the profile's particles relaxed with damped SPH + gravity at 2000 K)
    against WoMa's profile: radius from the particles' SPH volumes within 2%, interior density within
    2% (N = 2,616: 0.2% and 1.1%, docs/physics.md 6b). The body is the target of the canonical_aneos
    test above (N = 900 in all: 783 in the target), from the cache when that test ran first."""
    from taichi_sph.io.snapshot import write_snapshot
    from taichi_sph.recipes.planet import _swift_arrays, settled_planet

    body = settled_planet(0.887, 0.3, n=783, core_material="ANEOS_Fe85Si15", mantle_material="ANEOS_forsterite",
                          temperature=2000.0, tables=None)
    compare = load_tool("woma_reference").compare_settled
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "body.hdf5"
        arrays = _swift_arrays(body)
        write_snapshot(path, arrays, time=0.0, units=PLANETARY, dim=3, box_size=None, parameters={},
                       run_name="body")
        got = compare(path, REFERENCE)
    assert abs(got["volume_radius_over_woma"] - 1) < 0.02
    assert got["density_error_interior"] < 0.02


def test_mixture_temperature_and_energy_dispatch():
    mix = eos.planetary_eos(["iron", "ANEOS_forsterite"])
    mix.bind(PLANETARY)
    rho = np.array([8000.0, 3500.0]) / PLANETARY.density
    T = np.array([1500.0, 2500.0])
    mat = np.array([100, 400], dtype=np.int32)
    out = np.zeros((2, 2))

    @ti.kernel
    def run(rho: ti.types.ndarray(), T: ti.types.ndarray(), mat: ti.types.ndarray(), out: ti.types.ndarray()):
        for i in range(rho.shape[0]):
            u = mix.energy_at_temperature(rho[i], T[i], mat[i])
            out[i, 0] = u
            out[i, 1] = mix.temperature(rho[i], u, mat[i])

    run(rho, T, mat, out)
    for k, m in enumerate(mat):
        u = eos.energy_from_temperature(int(m), rho[k] * PLANETARY.density, T[k])
        np.testing.assert_allclose(out[k, 0] * PLANETARY.specific_energy, u, rtol=10 * EXACT)
    np.testing.assert_allclose(out[:, 1], T, rtol=1e-3)
