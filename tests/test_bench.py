"""tools/bench.py's measuring code runs against the code it measures (smoke tests on a tiny Sedov
blast; the figures themselves are the tool's output, never asserted)."""
import math

import taichi_sph as ts


def test_hydro_part_measures_a_tiny_blast(load_tool):
    """The hydro part's pass rates (which time the density and force kernels) give finite figures."""
    bench = load_tool("bench")
    (row,) = bench.part_hydro([8], 1)
    assert row["N"] == 512 and row["pairs"] > 512
    for key in ("t_step_s", "first_density_pairs_per_s", "later_density_pairs_per_s", "force_pairs_per_s",
                "density_and_force_pairs_per_s", "particle_updates_per_s", "density_iterations"):
        assert isinstance(row[key], float) and math.isfinite(row[key]) and row[key] > 0, (key, row[key])


def test_density_pass_counter_counts_later_passes(load_tool):
    """The counter that wraps the density kernel weighs a later pass by the particles it visits: with
    every h set 30% off its solution, each evaluation takes more than one pass."""
    bench = load_tool("bench")
    sim = ts.Simulation.from_scene("sedov", n=8, progress=False)
    bench._warm(sim, 1)
    n = sim.system.n
    sim.system.p.write({"h": 1.3 * sim.system.p.get("h")[:n]}, n)
    passes = bench._density_iterations(sim, steps=1)
    assert isinstance(passes, float) and 1.0 < passes < sim.system.hydro.max_iter, passes


def test_lists_part_counts_the_symmetric_gather(load_tool):
    """The lists part counts the symmetric gather's candidates, among them every listed neighbour, and the
    own-reach gather's, with finite timings."""
    bench = load_tool("bench")
    (row,) = bench.part_lists("sedov", [2], 1, n=8)
    assert row["N"] == 512 and row["substeps"] == 2 and row["t"] > 0
    assert row["candidates_per_particle"] >= row["listed_per_particle"] >= 1.0
    assert row["own_reach_candidates_per_particle"] >= 1.0
    for key in ("list_build_s", "symmetric_gather_s", "own_reach_gather_s"):
        assert math.isfinite(row[key]) and row[key] > 0, (key, row[key])


def test_main_job_runs_the_cli_per_time_step_mode(load_tool):
    """The main-job runner runs the CLI once per mode and sets each against global steps and 2 minutes
    (here a 6-minute impact at 400 particles)."""
    bench = load_tool("bench")
    rows = bench.main_job(["global", "individual"], ["n=400", "t_end=0.1h", "n_snapshots=1"])
    assert [r["timestep"] for r in rows] == ["global", "individual"]
    assert rows[0]["vs_global_wall"] == 1.0
    for r in rows:
        assert r["steps"] > 0 and r["particle_updates"] > 0 and r["wall_s"] > 0
        assert r["vs_2_min"] == r["wall_s"] / 120.0 and 0 <= r["energy"] < 1
