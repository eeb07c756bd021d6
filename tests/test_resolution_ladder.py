"""tools/resolution_ladder.py: reuse of matching runs, the comparison at a common time, the per-N table and
its "stops moving" verdict on constructed runs; one tiny real ladder (N = 200, 0.1 h)."""
import json

import pytest
from test_mass_ratio_study import _tool, read_csv  # tests/ is on sys.path (pytest's rootdir-less import)

ladder = _tool("resolution_ladder")


def resolved(n, seed, **extra):
    from taichi_sph.sweep import plan_sweep

    sets = {"b": "0.7", "n": str(n), **{k: str(v) for k, v in extra.items()}}
    return plan_sweep("benz1986", {"seed": [str(seed)]}, sets, "/nonexistent").resolved[0]


def write_run(rundir, params, history, status="completed"):
    """A run folder with a summary.json: ``history`` {time: (disk, disk_periapsis, iron, bound L)}."""
    rundir.mkdir(parents=True)
    hist = [{"time": t, "disk_mass_lunar": d, "disk_mass_lunar_periapsis": dp, "disk_iron_fraction": fe,
             "angular_momentum_LEM": L} for t, (d, dp, fe, L) in sorted(history.items())]
    (rundir / "summary.json").write_text(json.dumps({
        "scene": "benz1986", "status": status, "parameters": params, "n_particles": params["n"],
        "t": max(history), "impact_history": hist}))


def constructed_ladder(tmp_path):
    """N = 3008: three runs elsewhere (as the mass-ratio study leaves them) + one of another ratio;
    N = 10000: two runs of the ladder's own, to 12 h only."""
    other = tmp_path / "mass_ratio" / "b=0.7" / "modern"
    disks = {0: 1.2, 1: 1.5, 2: 1.8}  # at 12 h: mean 1.5, half-range 0.3
    for k, d in disks.items():
        write_run(other / f"seed={k}" / "runs" / "mass_ratio=0.14", resolved(3008, k),
                  {12.0: (d, d - 0.2, None if k == 0 else 0.0, 1.30 + 0.01 * k), 24.0: (9.0, 9.0, 0.5, 9.0)})
    write_run(other / "seed=0" / "runs" / "mass_ratio=0.2", {**resolved(3008, 0), "mass_ratio": 0.2},
              {12.0: (5.0, 5.0, 0.0, 2.0)})
    out = tmp_path / "ladder"
    for k, (d, L) in {0: (1.65, 1.45), 1: (1.75, 1.47)}.items():  # disk within 0.3 of 1.5; L far from 1.31
        write_run(out / "n=10000" / "runs" / f"seed={k}", resolved(10000, k), {6.0: (3.0, 3.0, 0.0, 1.0),
                                                                              12.0: (d, d - 0.2, 0.0, L)})
    return out, tmp_path / "mass_ratio"


def test_reuse_links_only_runs_with_the_same_parameters(tmp_path):
    out, source = constructed_ladder(tmp_path)
    made = ladder.reuse_runs([3008], [0, 1, 2], {}, out, [source])
    links = sorted(link.relative_to(out).as_posix() for link, _ in made)
    assert links == ["n=3008/runs/seed=0", "n=3008/runs/seed=1", "n=3008/runs/seed=2"]
    assert all(target.name == "mass_ratio=0.14" for _, target in made)  # not the 0.2 run
    assert ladder.reuse_runs([3008], [0, 1, 2], {}, out, [source]) == []  # linked once
    # a ladder of another impact (hotter planets) finds nothing to reuse; one of another length does
    assert ladder.reuse_runs([3008], [0], {"temperature": "3000"}, tmp_path / "other", [source]) == []
    assert len(ladder.reuse_runs([3008], [0, 1], {"t_end": "12h"}, tmp_path / "short", [source])) == 2
    with pytest.raises(ValueError):
        ladder.ladder_sweeps([3008], [0], {"seed": "1"})


def test_tables_verdict_and_figure(tmp_path):
    out, source = constructed_ladder(tmp_path)
    ladder.reuse_runs([3008], [0, 1, 2], {}, out, [source])
    runs_csv, points_csv, png, rows, points, t = ladder.report(out)
    assert t == 12.0  # the latest time every run reached
    assert [(r["n"], r["seed"]) for r in rows] == [(3008, 0), (3008, 1), (3008, 2), (10000, 0), (10000, 1)]
    assert all(r["t_h"] == 12.0 for r in rows)
    assert rows[0]["source"].endswith("mass_ratio=0.14") and rows[3]["source"] == ""
    p3, p10 = points
    assert p3["realisations"] == 3 and p3["disk_mass_lunar_mean"] == pytest.approx(1.5)
    assert p3["disk_mass_lunar_min"] == pytest.approx(1.2) and p3["disk_mass_lunar_std"] == pytest.approx(0.3)
    assert p3["disk_iron_fraction_n"] == 2  # the run without a disk iron fraction is left out of its mean
    assert p10["disk_mass_lunar_change"] == pytest.approx(0.2) and p10["disk_mass_lunar_within"] == "yes"
    assert p10["angular_momentum_LEM_within"] == "no"  # 1.46 - 1.31 > max half-range 0.01
    assert ladder.stops_moving(points, "disk_mass_lunar")[0] == 3008
    n, why = ladder.stops_moving(points, "angular_momentum_LEM")
    assert n is None and why.startswith("not yet")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 30_000
    assert len(read_csv(runs_csv)) == 5 and read_csv(points_csv)[1]["disk_mass_lunar_within"] == "yes"
    md = (out / "resolution_ladder.md").read_text()
    assert md.startswith("At t = 12 h.") and "| 3008 | 3 | 1.5 [1.2, 1.8] |" in md
    assert "| 10000 | 2 | 1.7 [1.65, 1.75]; change +0.2, within: yes |" in md
    assert "- bound angular momentum: not yet: still moving between N = 3008 and N = 10000" in md
    # at 24 h only the N = 3008 runs count; at 6 h only the N = 10000 ones
    _, _, _, rows24, points24, _ = ladder.report(out, at=24.0)
    assert [p["n"] for p in points24 if p["realisations"]] == [3008]
    assert points24[0]["disk_mass_lunar_mean"] == pytest.approx(9.0)
    assert {r["status"] for r in rows24 if r["n"] == 10000} == {"not at t"}
    _, _, _, _, points6, _ = ladder.report(out, at=6.0)
    assert [p["realisations"] for p in points6] == [0, 2]
    assert ladder.stops_moving(points6, "disk_mass_lunar")[1].startswith("undetermined")
    # the command line
    assert ladder.main(["--out", str(out), "--plot-only", "--at", "12"]) == 0
    assert ladder.main(["--out", str(out), "--plot-only", "--n", "3008,x"]) == 2
    assert ladder.main(["--out", str(out), "--plot-only", "--threads-per-run", "0"]) == 2
    assert ladder.main(["--out", str(tmp_path / "empty"), "--plot-only"]) == 2


def test_single_realisations_are_undetermined():
    pts = [{"n": 3008, "x_mean": 1.0, "x_min": 1.0, "x_max": 1.0, "x_n": 1},
           {"n": 10000, "x_mean": 1.1, "x_min": 1.1, "x_max": 1.1, "x_n": 1}]
    assert ladder._step(pts[0], pts[1], "x") == (pytest.approx(0.1), "undetermined")


def test_layout_options_reach_the_sweeps(tmp_path, monkeypatch):
    seen = {}
    monkeypatch.setattr(ladder, "run_ladder", lambda *a, **kw: seen.update(kw) or [])
    ladder.main(["--out", str(tmp_path), "--n", "3008", "--seeds", "2", "--workers", "1",
                 "--threads-per-run", "1", "--quiet"])
    assert seen["workers"] == 1 and seen["threads_per_run"] == 1


def test_a_tiny_real_ladder(tmp_path):
    """N = 200, one realisation, 0.1 h: the sweep runs, the table reads its history at its end."""
    # mass ratio 0.1: the planets the tiny mass-ratio study settled (cached)
    res = ladder.run_ladder([200], [0], {"t_end": "0.1h", "n_snapshots": "2", "mass_ratio": "0.1"}, tmp_path,
                            workers=1, progress=False)
    assert [r.ok for r in res] == [True]
    _, _, _, rows, points, t = ladder.report(tmp_path)
    assert t == pytest.approx(0.1) and rows[0]["n_particles"] == 200 and rows[0]["t_h"] == pytest.approx(0.1)
    assert points[0]["realisations"] == 1 and points[0]["angular_momentum_LEM_mean"] is not None


def test_include_adds_the_rows_of_an_earlier_table(tmp_path):
    out, source = constructed_ladder(tmp_path)
    ladder.reuse_runs([3008], [0, 1, 2], {}, out, [source])
    runs_csv = ladder.report(out)[0]  # at 12 h
    earlier = tmp_path / "earlier.csv"
    earlier.write_text(runs_csv.read_text())
    # a new folder with only a N = 30000 run: the earlier rows give the lower levels
    new = tmp_path / "new"
    write_run(new / "n=30000" / "runs" / "seed=0", resolved(30000, 0), {12.0: (1.72, 1.5, 0.0, 1.31)})
    _, _, _, rows, points, t = ladder.report(new, include=[earlier])
    assert t == 12.0 and [p["n"] for p in points] == [3008, 10000, 30000]
    assert [p["realisations"] for p in points] == [3, 2, 1]
    assert points[1]["disk_mass_lunar_mean"] == pytest.approx(1.7)
    assert points[2]["disk_mass_lunar_change"] == pytest.approx(0.02)
    assert points[2]["disk_mass_lunar_within"] == "yes"  # within the 10k level's half-range, 0.05
    assert rows[0]["source"].endswith("mass_ratio=0.14") and rows[-1]["source"] == ""
    # a run under the folder replaces the included row of the same N and seed
    write_run(new / "n=10000" / "runs" / "seed=0", resolved(10000, 0), {12.0: (2.65, 2.45, 0.0, 1.45)})
    _, _, _, rows, points, _ = ladder.report(new, include=[earlier])
    assert len(rows) == 6 and points[1]["disk_mass_lunar_mean"] == pytest.approx(2.2)
    # an earlier table made at another time is refused, with the time to give
    with pytest.raises(ValueError, match="give --at 12"):
        ladder.report(new, at=24.0, include=[earlier])
    assert ladder.main(["--out", str(new), "--plot-only", "--include", str(earlier)]) == 0
    assert ladder.main(["--out", str(new), "--plot-only", "--include", str(tmp_path / "none.csv")]) == 2
    assert ladder.main(["--out", str(tmp_path / "empty"), "--plot-only", "--include", str(earlier)]) == 0
