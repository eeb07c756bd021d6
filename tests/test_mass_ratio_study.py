"""tools/mass_ratio_study.py: the study's plan, its tables and figure on a constructed study folder, its
command line, and one tiny real study (two series, two realisations, N = 200, 0.05 h)."""
import csv
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from taichi_sph.units import L_EM, PLANETARY

ROOT = Path(__file__).resolve().parents[1]


def _tool(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


study = _tool("mass_ratio_study")


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


SWEEP_HEADER = ["mass_ratio", "run", "status", "action", "disk_mass_lunar", "disk_mass_lunar_periapsis",
                "disk_iron_fraction", "disk_iron_fraction_periapsis", "disk_impactor_fraction",
                "escaping_mass_lunar", "largest_clump_mass_lunar", "angular_momentum_LEM", "n_particles",
                "message"]


def make_sweep(out, series, numerics, seed, points, t_end=24.0, n=3008):
    """A sweep folder as run_sweep leaves it: sweep.json, sweep.csv, runs/*/summary.json.

    ``points``: {q: None (failed) or dict of metrics, with ``L`` the collision's angular momentum in L_EM}.
    """
    folder = study.sweep_dir(out, series, numerics, seed)
    key, value = series.split("=")
    names = [f"mass_ratio={q:g}" for q in points]
    (folder / "runs").mkdir(parents=True)
    (folder / "sweep.json").write_text(json.dumps({
        "scene": "benz1986", "grid": {"mass_ratio": [f"{q:g}" for q in points]},
        "sets": {key: value, "numerics": numerics, "seed": str(seed)},
        "points": [{"run": name, "mass_ratio": f"{q:g}"} for name, q in zip(names, points)]}))
    lines = [",".join(SWEEP_HEADER)]
    for name, (q, m) in zip(names, points.items()):
        rundir = folder / "runs" / name
        rundir.mkdir()
        if m is None:
            lines.append(",".join([f"{q:g}", name, "failed", "ran", *[""] * 9, "exit code 3: run failed"]))
            continue
        L_internal = m["L"] * L_EM / PLANETARY.angular_momentum
        vals = [m["disk"], m["disk_p"], m["iron"], m["iron_p"], 0.9, 0.2, m.get("clump", 0.5), m.get("bound", 1.1)]
        final = dict(zip(SWEEP_HEADER[4:12], vals))
        history = [{**{k: 2 * v for k, v in final.items()}, "time": t} for t in (0.0, 6.0, 12.0) if t < t_end]
        (rundir / "summary.json").write_text(json.dumps({
            "status": "completed", "t": t_end, "n_particles": n,
            "diagnostics": [{"angular_momentum": [0.0, 0.0, L_internal], "time": 0.0}],
            "impact_history": [*history, {**final, "time": t_end}]}))  # twice the final values before the end
        lines.append(",".join([f"{q:g}", name, "completed", "ran", *[f"{v!r}" for v in vals], str(n), ""]))
    (folder / "sweep.csv").write_text("\n".join(lines) + "\n")
    return folder


def constructed_study(out):
    """L_total=1.0 modern, seeds 0-2 at 0.1, 0.14, 0.2: disk = base + 0.3 seed (mean base + 0.3, min base,
    max base + 0.6, std 0.3); b=0.7 modern, seed 0, with 0.2 failed; L_total=1.0 seed numerics, seed 0."""
    base = {0.1: 0.4, 0.14: 1.4, 0.2: 0.0}
    iron = {0.1: 0.45, 0.14: 0.05, 0.2: 0.0}
    for k in range(3):
        make_sweep(out, "L_total=1.0", "modern", k, {
            q: {"disk": base[q] + 0.3 * k, "disk_p": 0.5 * (base[q] + 0.3 * k), "iron": iron[q], "iron_p": iron[q],
                "L": 1.0, "bound": 0.9 + 0.01 * k} for q in base})
    make_sweep(out, "b=0.7", "modern", 0, {0.1: {"disk": 0.6, "disk_p": 0.5, "iron": 0.0, "iron_p": 0.0, "L": 0.9},
                                          0.14: {"disk": 1.6, "disk_p": 1.2, "iron": 0.0, "iron_p": 0.0, "L": 1.25},
                                          0.2: None})
    make_sweep(out, "L_total=1.0", "seed", 0, {0.14: {"disk": 0.7, "disk_p": 0.6, "iron": 0.1, "iron_p": 0.1,
                                                      "L": 1.0}}, t_end=8.0)


def test_plan_order_folders_and_bad_input(tmp_path):
    plan = study.study_sweeps(["L_total=1.0", "b=0.7"], ["modern", "seed"], [0, 2], [0.1, 0.2], {"n": "500"},
                              tmp_path)
    assert [p[0].relative_to(tmp_path).as_posix() for p in plan] == [
        "L_total=1.0/modern/seed=0", "L_total=1.0/modern/seed=2", "L_total=1.0/seed/seed=0",
        "L_total=1.0/seed/seed=2", "b=0.7/modern/seed=0", "b=0.7/modern/seed=2", "b=0.7/seed/seed=0",
        "b=0.7/seed/seed=2"]
    assert plan[0][1] == {"mass_ratio": [0.1, 0.2]}
    assert plan[0][2] == {"n": "500", "L_total": "1.0", "numerics": "modern", "seed": "0"}
    assert plan[-1][2] == {"n": "500", "b": "0.7", "numerics": "seed", "seed": "2"}
    assert "L_total" not in plan[-1][2] and "b" not in plan[0][2]
    with pytest.raises(ValueError, match="seed"):
        study.study_sweeps(["b=0.7"], ["modern"], [0], [0.1], {"seed": "3"}, tmp_path)
    assert study.ratios()[0] == 0.08 and study.ratios()[-1] == 0.24 and len(study.ratios()) == 9
    with pytest.raises(ValueError):
        study.ratios(5)
    assert study.parse_ratios("0.1,0.14") == [0.1, 0.14]  # a subset may have fewer than MIN_COUNT ratios
    for bad in ("c=1", "b=x", ""):
        with pytest.raises(ValueError):
            study.parse_series(bad)
    with pytest.raises(ValueError):
        study.parse_numerics("modern,ancient")
    with pytest.raises(ValueError):
        study.parse_seeds("0,-1")


def test_tables_of_a_constructed_study(tmp_path):
    constructed_study(tmp_path)
    rows = study.study_table(tmp_path)
    assert len(rows) == 9 + 3 + 1
    by = {(r["series"], r["numerics"], r["seed"], r["mass_ratio"]): r for r in rows}
    r = by[("L_total=1.0", "modern", 2, 0.14)]
    assert r["disk_mass_lunar"] == pytest.approx(2.0) and r["t_end_h"] == 24.0 and r["n_particles"] == 3008
    assert by[("L_total=1.0", "seed", 0, 0.14)]["t_end_h"] == 8.0
    assert r["L_initial_LEM"] == pytest.approx(1.0, rel=1e-12)
    assert r["run"] == "L_total=1.0/modern/seed=2/runs/mass_ratio=0.14"
    assert r["matches_seed"] is True and r["matches_seed_periapsis"] is False  # 2.0 > 1.5 but 1.0 < 1.5
    assert by[("L_total=1.0", "modern", 0, 0.14)]["matches_seed"] is False  # 1.4 < 1.5
    assert by[("L_total=1.0", "modern", 0, 0.1)]["matches_seed"] is True  # iron 0.45 > 0.3
    fail = by[("b=0.7", "modern", 0, 0.2)]
    assert fail["status"] == "failed" and fail["disk_mass_lunar"] is None and fail["matches_seed"] is None
    assert "run failed" in fail["message"]

    points = study.point_table(rows)
    pts = {(p["series"], p["numerics"], p["mass_ratio"]): p for p in points}
    assert len(points) == 3 + 2 + 1  # the failed b=0.7 point has no realisation
    p = pts[("L_total=1.0", "modern", 0.14)]
    assert p["realisations"] == 3 and p["seeds"] == "0 1 2" and p["n_particles"] == 3008 and p["t_end_h"] == 24.0
    assert p["disk_mass_lunar_mean"] == pytest.approx(1.7) and p["disk_mass_lunar_min"] == pytest.approx(1.4)
    assert p["disk_mass_lunar_max"] == pytest.approx(2.0) and p["disk_mass_lunar_std"] == pytest.approx(0.3)
    assert p["disk_mass_lunar_periapsis_mean"] == pytest.approx(0.85)
    assert p["angular_momentum_LEM_mean"] == pytest.approx(0.91)
    assert p["matches_seed"] is True and p["matches_seed_periapsis"] is False
    assert p["realisations_matching"] == 2 and p["realisations_matching_periapsis"] == 0
    assert pts[("L_total=1.0", "modern", 0.2)]["matches_seed"] is True  # mean of 0, 0.3, 0.6: 0.3 < 0.5
    assert pts[("L_total=1.0", "modern", 0.2)]["realisations_matching"] == 2  # 0.6 is not below 0.5
    one = pts[("b=0.7", "modern", 0.14)]
    assert one["realisations"] == 1 and one["disk_mass_lunar_std"] == 0.0
    assert one["L_initial_LEM_mean"] == pytest.approx(1.25)

    # selections: a series spelt differently, a seed subset, a ratio subset
    assert {r["series"] for r in study.study_table(tmp_path, selection={"series": ["L_total=1"]})} == {"L_total=1.0"}
    sub = study.study_table(tmp_path, selection={"series": ["L_total=1.0"], "numerics": ["modern"], "seeds": [0, 1],
                                                 "ratios": [0.14]})
    assert [(r["seed"], r["mass_ratio"]) for r in sub] == [(0, 0.14), (1, 0.14)]


def test_measures_at_a_common_time(tmp_path):
    """--at 12: every measure from the runs' impact_history at 12 h (twice the final values in the
    constructed study); the 8 h run never got there and drops out of the points."""
    constructed_study(tmp_path)
    rows = study.study_table(tmp_path, at=12.0)
    by = {(r["series"], r["numerics"], r["seed"], r["mass_ratio"]): r for r in rows}
    r = by[("L_total=1.0", "modern", 2, 0.14)]
    assert r["disk_mass_lunar"] == pytest.approx(4.0) and r["angular_momentum_LEM"] == pytest.approx(1.84)
    assert r["t_end_h"] == 12.0 and r["status"] == "completed" and r["matches_seed"] is True
    short = by[("L_total=1.0", "seed", 0, 0.14)]
    assert short["status"] == "not at t" and short["disk_mass_lunar"] is None and short["matches_seed"] is None
    points = study.point_table(rows)
    assert not [p for p in points if p["numerics"] == "seed"]
    p = [p for p in points if p["series"] == "L_total=1.0" and p["mass_ratio"] == 0.14][0]
    assert p["disk_mass_lunar_mean"] == pytest.approx(3.4) and p["t_end_h"] == 12.0
    assert study.main(["--out", str(tmp_path), "--plot-only", "--at", "12"]) == 0
    assert len(read_csv(tmp_path / "mass_ratio_at12h_points.csv")) == 5
    assert study.main(["--out", str(tmp_path), "--plot-only", "--at", "-1"]) == 2


def test_regime_rule_at_the_boundaries():
    assert study.matches_seed(0.2, {"disk_mass_lunar": 0.3}) is True
    assert study.matches_seed(0.2, {"disk_mass_lunar": 0.6}) is False
    assert study.matches_seed(0.165, {"disk_mass_lunar": 2.0, "disk_iron_fraction": 0.0}) is None
    assert study.matches_seed(0.16, {"disk_mass_lunar": 2.0, "disk_iron_fraction": 0.0}) is True
    assert study.matches_seed(0.16, {"disk_mass_lunar": 2.0, "disk_iron_fraction": 0.5}) is False
    assert study.matches_seed(0.1, {"disk_iron_fraction": None}) is None
    assert study.matches_seed(0.1, {"disk_iron_fraction_periapsis": 0.5}, criterion="periapsis") is True
    assert study.regime(0.12) == "0.12-0.16" and study.regime(0.11) == "< 0.12" and study.regime(0.18) == "> 0.17"


def test_report_and_command_line(tmp_path):
    constructed_study(tmp_path)
    runs_csv, points_csv, png, rows, points = study.report(tmp_path)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 50_000
    runs = read_csv(runs_csv)
    assert len(runs) == 13 and set(study.RUN_COLUMNS) <= set(runs[0])
    pts = read_csv(points_csv)
    assert len(pts) == 6 and {"disk_mass_lunar_mean", "disk_mass_lunar_min", "disk_mass_lunar_max",
                              "disk_mass_lunar_std", "disk_mass_lunar_periapsis_mean"} <= set(pts[0])
    md = (tmp_path / "mass_ratio_points.md").read_text().splitlines()
    assert len(md) == 2 + 6
    line = [x for x in md if x.startswith("| L_total=1.0 | modern | 3008 | 24 | 0.14 | 3 |")]
    assert len(line) == 1 and "| 1.00 [1.00, 1.00] | 1.70 [1.40, 2.00] | 0.85 [0.70, 1.00] |" in line[0]
    assert line[0].endswith("| 0.12-0.16 | yes / no (2, 0 of 3) |")
    # --plot-only over everything, then over a selection (the tables shrink to it)
    assert study.main(["--out", str(tmp_path), "--plot-only", "--quiet"]) == 0
    assert len(read_csv(runs_csv)) == 13
    assert study.main(["--out", str(tmp_path), "--plot-only", "--series", "L_total=1.0", "--numerics", "modern",
                       "--seeds", "0,1"]) == 0
    assert len(read_csv(runs_csv)) == 6 and {r["seed"] for r in read_csv(runs_csv)} == {"0", "1"}
    # bad input: one line on stderr, exit 2, nothing run
    for bad in (["--count", "3"], ["--series", "v=3"], ["--set", "seed=4"], ["--ratios", "0.1,x"],
                ["--ratios", "0.1", "--count", "9"], ["--numerics", "old"], ["--set", "nonsense=1"],
                ["--workers", "0"], ["--threads-per-run", "0"]):
        assert study.main(["--out", str(tmp_path), "--plot-only", *bad]) == 2, bad
    assert study.main(["--out", str(tmp_path / "empty"), "--plot-only"]) == 2


def test_layout_options_reach_the_sweeps(tmp_path, monkeypatch):
    """--workers and --threads-per-run are handed to every sweep of the study (two studies can share
    two cores with one thread each)."""
    seen = {}
    monkeypatch.setattr(study, "run_study", lambda *a, **kw: seen.update(kw) or [])
    study.main(["--out", str(tmp_path), "--series", "b=0.7", "--numerics", "seed", "--seeds", "1",
                "--ratios", "0.16", "--workers", "1", "--threads-per-run", "1", "--quiet"])
    assert seen["workers"] == 1 and seen["threads_per_run"] == 1


def test_earlier_runs_included_from_a_study_table(tmp_path):
    """--include: the rows of an earlier report's table join the runs under DIR; a run under DIR
    replaces the included row of the same series, numerics, seed, ratio, N and time."""
    constructed_study(tmp_path / "old")
    old_csv = study.report(tmp_path / "old")[0]
    new = tmp_path / "new"
    make_sweep(new, "L_total=1.0", "modern", 0, {0.14: {"disk": 1.9, "disk_p": 1.0, "iron": 0.0, "iron_p": 0.0,
                                                       "L": 1.0}})
    make_sweep(new, "L_total=1.2", "modern", 0, {0.14: {"disk": 2.2, "disk_p": 1.8, "iron": 0.0, "iron_p": 0.0,
                                                       "L": 1.2}})
    rows = study.report(new, include=[old_csv])[3]
    assert len(rows) == 14
    by_key = {(r["series"], r["numerics"], r["seed"], r["mass_ratio"]): r for r in rows}
    replaced = by_key[("L_total=1.0", "modern", 0, 0.14)]
    assert replaced["disk_mass_lunar"] == 1.9 and replaced["source"] == ""
    kept = by_key[("L_total=1.0", "modern", 1, 0.14)]
    assert kept["disk_mass_lunar"] == pytest.approx(1.7) and kept["source"] == "mass_ratio_study.csv"
    assert kept["matches_seed"] is True and by_key[("b=0.7", "modern", 0, 0.2)]["status"] == "failed"
    pts = {(p["series"], p["mass_ratio"]): p for p in study.point_table(rows)
           if p["numerics"] == "modern"}
    assert pts[("L_total=1.0", 0.14)]["disk_mass_lunar_mean"] == pytest.approx((1.9 + 1.7 + 2.0) / 3)
    assert pts[("L_total=1.2", 0.14)]["realisations"] == 1
    # the command line: a selection applies to the included rows too; bad files are refused (exit 2)
    assert study.main(["--out", str(new), "--plot-only", "--include", str(old_csv), "--series", "b=0.7"]) == 0
    assert {r["series"] for r in read_csv(new / "mass_ratio_study.csv")} == {"b=0.7"}
    assert study.main(["--out", str(tmp_path / "only"), "--plot-only", "--include", str(old_csv)]) == 0
    assert len(read_csv(tmp_path / "only" / "mass_ratio_study.csv")) == 13
    (tmp_path / "other.csv").write_text("a,b\n1,2\n")
    for bad in (tmp_path / "missing.csv", tmp_path / "other.csv"):
        assert study.main(["--out", str(new), "--plot-only", "--include", str(bad)]) == 2


def test_a_tiny_real_study_runs_and_resumes(tmp_path):
    """Two series (L_total = 1.0 L_EM with two realisations, b = 0.7 with one), ratio 0.1, N = 200, 0.05 h:
    the L_total series starts at 1.0 L_EM to 1e-6, the b series elsewhere; the realisations place their
    particles differently; running again runs nothing."""
    import h5py

    sets = {"n": "200", "t_end": "0.05h", "n_snapshots": "1"}
    kw = dict(workers=1, progress=False)
    results = study.run_study(["L_total=1.0"], ["modern"], [0, 1], [0.1], sets, tmp_path, **kw)
    results += study.run_study(["b=0.7"], ["modern"], [0], [0.1], sets, tmp_path, **kw)
    assert [r.ok for r in results] == [True, True, True], [r.rows for r in results]
    rows = study.study_table(tmp_path)
    by = {(r["series"], r["seed"]): r for r in rows}
    assert set(by) == {("L_total=1.0", 0), ("L_total=1.0", 1), ("b=0.7", 0)}
    for k in (0, 1):
        assert by[("L_total=1.0", k)]["L_initial_LEM"] == pytest.approx(1.0, abs=1e-6)
        assert by[("L_total=1.0", k)]["t_end_h"] == pytest.approx(0.05)
    assert abs(by[("b=0.7", 0)]["L_initial_LEM"] - 1.0) > 0.01

    def positions(seed):
        path = tmp_path / by[("L_total=1.0", seed)]["run"] / "snapshot_0000.hdf5"
        with h5py.File(path, "r") as f:
            return np.asarray(f["PartType0/Coordinates"])

    x0, x1 = positions(0), positions(1)
    assert x0.shape == x1.shape and not np.allclose(x0, x1)
    points = study.point_table(rows)
    assert [p["realisations"] for p in points if p["series"] == "L_total=1.0"] == [2]
    again = study.run_study(["L_total=1.0"], ["modern"], [0, 1], [0.1], sets, tmp_path, **kw)
    assert all(row["action"] == "skipped" for r in again for row in r.rows)
