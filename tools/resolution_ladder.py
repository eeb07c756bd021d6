"""Resolution ladder of the default impact: ``benz1986`` (mass ratio 0.14, b = 0.7) at several N and realisations.

    python tools/resolution_ladder.py --out sweeps/ladder --n 3008,10000,30000 --seeds 0,1,2 --workers 1
    python tools/resolution_ladder.py --out sweeps/ladder --n 10000 --seeds 0 --set t_end=12h --workers 1
    python tools/resolution_ladder.py --out sweeps/ladder --reuse sweeps/mass_ratio --n 3008 --seeds 0,1,2
    python tools/resolution_ladder.py --out sweeps/ladder --plot-only --at 12      # compare at t = 12 h
    python tools/resolution_ladder.py --out sweeps/ladder --plot-only --include OLD/resolution_ladder.csv

Each N is one :func:`taichi_sph.sweep.run_sweep` over ``seed`` (the particle placement of both
planets) in ``DIR/n=<N>/`` (resumable: re-run the same command). The impact is the scene's default,
with ``b=0.7`` written out, so that a run of the mass-ratio study (``tools/mass_ratio_study.py``,
series ``b=0.7``, modern numerics, ratio 0.14) has exactly the same parameters: ``--reuse DIR``
links every completed run under DIR whose ``summary.json`` parameters equal a ladder point's into
``DIR/n=<N>/runs/`` instead of running it again (the simulated time ``t_end`` may differ: the
comparison is made at one time that every run reached). ``--include CSV`` adds the rows of an
earlier report's ``resolution_ladder.csv`` (runs whose folders are no longer at hand), compared at
the same time; a run under DIR replaces an included row of the same N and seed.

The comparison is made at one simulated time, ``--at`` hours (default: the latest time every run
reached), read from each run's ``impact_history`` (the outcome measures at every snapshot), so a
costly large-N run may stop earlier than the small ones and still be compared with them at its end.
Measures: the disk mass by the equivalent-circular-orbit rule (Canup 2004, Icarus 168, 433:
a_eq = h^2 / (G M_p) > R_p) and by the periapsis rule (q = a_eq / (1 + e) > R_p), the disk's iron
mass fraction and the bound (planet + disk) angular momentum in L_EM (:mod:`taichi_sph.analysis.impact`).

Outputs: ``DIR/resolution_ladder.csv`` (one row per run), ``DIR/resolution_ladder_points.csv`` (per
N: realisations, mean, min, max, sample std of each measure, and the change from the N below it),
``DIR/resolution_ladder.md`` (the table and the verdicts in Markdown),
``DIR/resolution_ladder.png`` (each measure against N: mean with the min-max range of the
realisations as the error bar, each realisation a dot).

When has the answer stopped moving? For consecutive levels N1 < N2 the change of the mean is called
"within the error bar" when |mean(N2) - mean(N1)| is at most the larger half-range (max - min) / 2 of
the two levels' realisations; it is "undetermined" when neither level has two realisations. The
answer has stopped moving at the lowest N from which every step up is within the error bar.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

SCENE = "benz1986"
#: The default impact, its impact parameter written out (the scene's default b).
DEFAULT_SETS = {"b": "0.7"}
LADDER_N = (3008, 10000, 30000)
SEEDS = (0, 1, 2)
METRICS = ("disk_mass_lunar", "disk_mass_lunar_periapsis", "disk_iron_fraction", "angular_momentum_LEM")
LABELS = {
    "disk_mass_lunar": r"disk mass, circular-orbit rule [$M_\mathrm{Moon}$]",
    "disk_mass_lunar_periapsis": r"disk mass, periapsis rule [$M_\mathrm{Moon}$]",
    "disk_iron_fraction": "disk iron mass fraction",
    "angular_momentum_LEM": r"bound angular momentum [$L_\mathrm{EM}$]",
}
RUN_COLUMNS = ("n", "n_particles", "seed", "t_h", "t_end_h", *METRICS, "status", "run", "source")


def parse_ints(text: str, what: str) -> list[int]:
    try:
        out = [int(float(v)) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"--{what} {text!r}: expected integers separated by commas") from None
    if not out or any(v < 0 for v in out):
        raise ValueError(f"--{what} {text!r}: expected non-negative integers")
    return out


def level_dir(out, n: int) -> Path:
    return Path(out) / f"n={n}"


def ladder_sweeps(ns, seeds, sets=None, out="sweeps/ladder"):
    """(folder, grid, sets) of each N, in the order given."""
    sets = {**DEFAULT_SETS, **dict(sets or {})}
    for key in ("n", "seed"):
        if key in sets:
            raise ValueError(f"--set {key}: the ladder sets it (use --n, --seeds)")
    return [(level_dir(out, n), {"seed": [str(s) for s in seeds]}, {**sets, "n": str(n)}) for n in ns]


#: Parameters a reused run may differ in: how long it ran (the comparison is at one time, ``--at``).
REUSE_IGNORES = ("t_end",)


def _norm(params: dict) -> str:
    return json.dumps({k: v for k, v in params.items() if k not in REUSE_IGNORES}, sort_keys=True, default=str)


def reuse_runs(ns, seeds, sets, out, sources) -> list[tuple[Path, Path]]:
    """Link completed runs under ``sources`` whose parameters equal a ladder point's into the ladder
    (``DIR/n=<N>/runs/seed=<k>`` -> the run folder). Returns the (link, target) pairs made."""
    from taichi_sph.sweep import plan_sweep

    wanted = {}
    for folder, grid, st in ladder_sweeps(ns, seeds, sets, out):
        plan = plan_sweep(SCENE, grid, st, folder)
        for i, params in enumerate(plan.resolved):
            wanted[_norm(params)] = plan.rundir(i)
    made = []
    for src in sources:
        for summary_path in sorted(Path(src).rglob("summary.json")):
            try:
                summary = json.loads(summary_path.read_text())
            except (OSError, ValueError):
                continue
            if summary.get("status") != "completed" or summary.get("scene") not in (SCENE, None):
                continue
            link = wanted.get(_norm(summary.get("parameters") or {}))
            if link is None or link.exists() or link.is_symlink():
                continue
            link.parent.mkdir(parents=True, exist_ok=True)
            os.symlink(summary_path.parent.resolve(), link, target_is_directory=True)
            made.append((link, summary_path.parent.resolve()))
    return made


def run_ladder(ns, seeds, sets=None, out="sweeps/ladder", reuse=(), **sweep_kwargs):
    """Link reusable runs, then run (or resume) each N's sweep over the seeds."""
    link = (lambda: reuse_runs(ns, seeds, sets, out, reuse)) if reuse else None
    return _study().run_sweeps(ladder_sweeps(ns, seeds, sets, out), before=link, **sweep_kwargs)


# ----------------------------------------------------------------------- tables
def _study():
    """tools/mass_ratio_study.py (its impact_history reader and CSV writer), loaded by path."""
    import importlib.util

    name = "mass_ratio_study"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, Path(__file__).resolve().parent / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name]


def _finite(v):
    return v is not None and isinstance(v, (int, float)) and math.isfinite(v)


def collect(out) -> list[dict]:
    """Every run of the ladder under ``out``: the points of each ``DIR/n=<N>/sweep.json`` and any other
    run folder in ``DIR/n=<N>/runs/`` (links made by ``--reuse``), with N, seed and summary."""
    runs = []
    for level in sorted(Path(out).glob("n=*"), key=lambda p: p.name):
        try:
            n = int(float(level.name.split("=", 1)[1]))
        except ValueError:
            continue
        names = []
        if (level / "sweep.json").exists():
            names = [p["run"] for p in json.loads((level / "sweep.json").read_text()).get("points", [])]
        if (level / "runs").is_dir():
            names += sorted(p.name for p in (level / "runs").iterdir() if p.is_dir() and p.name not in names)
        for name in names:
            rundir = level / "runs" / name
            try:
                summary = json.loads((rundir / "summary.json").read_text())
            except (OSError, ValueError):
                summary = None
            seed = (summary or {}).get("parameters", {}).get("seed")
            if seed is None:
                seed = int(name.split("=", 1)[1]) if name.startswith("seed=") else 0
            runs.append({"n": n, "seed": int(seed), "rundir": rundir, "summary": summary,
                         "source": str(rundir.resolve()) if rundir.is_symlink() else ""})
    return runs


def included_rows(path) -> list[dict]:
    """The rows of an earlier report's ``resolution_ladder.csv`` (each measured at its ``t_h``);
    ``source`` names the file for rows that had none."""
    study = _study()
    path = Path(path)
    records = study.read_included(path, RUN_COLUMNS)
    rows = []
    for r in records:
        n_particles = study._float(r["n_particles"])
        rows.append({**r, "n": int(float(r["n"])), "seed": int(float(r["seed"])),
                     "n_particles": None if n_particles is None else int(n_particles),
                     "t_h": study._float(r["t_h"]), "t_end_h": study._float(r["t_end_h"]),
                     **{k: study._float(r[k]) for k in METRICS}, "source": r["source"] or path.name})
    return rows


def common_time(runs) -> float | None:
    """The latest snapshot time every completed run reached (hours)."""
    ends = [float(r["summary"]["impact_history"][-1]["time"]) for r in runs
            if r["summary"] and r["summary"].get("status") == "completed" and r["summary"].get("impact_history")]
    return min(ends) if ends else None


def run_table(runs, at: float | None) -> list[dict]:
    rows = []
    for r in sorted(runs, key=lambda r: (r["n"], r["seed"])):
        s = r["summary"] or {}
        row = {"n": r["n"], "n_particles": s.get("n_particles"), "seed": r["seed"], "t_end_h": s.get("t"),
               "status": s.get("status", "missing"), "run": str(r["rundir"]), "source": r["source"], "t_h": None}
        entry = _study().history_at(s, at) if s.get("status") == "completed" else None
        if entry is None and s.get("status") == "completed":
            row["status"] = "not at t"  # completed, but never reached the comparison time
        if entry is not None:
            row["t_h"] = float(entry["time"])
            for key in METRICS:
                v = entry.get(key)
                row[key] = float(v) if _finite(v) else None
        rows.append(row)
    return rows


def point_table(rows) -> list[dict]:
    """Per N: realisations, mean / min / max / std of each measure, the change of the mean from the N
    below and whether it lies within the error bar (see the module's docstring)."""
    levels = sorted({r["n"] for r in rows})
    out = []
    for n in levels:
        members = [r for r in rows if r["n"] == n and r["t_h"] is not None]
        p = {"n": n, "realisations": len(members), "seeds": " ".join(str(m["seed"]) for m in members),
             "t_h": members[0]["t_h"] if members else None}
        for key in METRICS:
            vals = np.array([m[key] for m in members if _finite(m.get(key))], dtype=float)
            if len(vals):
                p.update({f"{key}_mean": vals.mean(), f"{key}_min": vals.min(), f"{key}_max": vals.max(),
                          f"{key}_std": vals.std(ddof=1) if len(vals) > 1 else 0.0, f"{key}_n": len(vals)})
            else:
                p.update({f"{key}_mean": None, f"{key}_min": None, f"{key}_max": None, f"{key}_std": None,
                          f"{key}_n": 0})
        out.append(p)
    for lower, upper in zip(out, out[1:]):
        for key in METRICS:
            upper[f"{key}_change"], upper[f"{key}_within"] = _step(lower, upper, key)
    return out


def _step(lower: dict, upper: dict, key: str):
    a, b = lower.get(f"{key}_mean"), upper.get(f"{key}_mean")
    if a is None or b is None:
        return None, "undetermined"
    change = b - a
    spreads = [(p[f"{key}_max"] - p[f"{key}_min"]) / 2 for p in (lower, upper) if p[f"{key}_n"] >= 2]
    if not spreads:
        return change, "undetermined"
    return change, "yes" if abs(change) <= max(spreads) else "no"


def stops_moving(points, key: str):
    """The lowest N from which every step up is within the error bar; None if there is none (or the
    steps are undetermined), with a one-line reason."""
    if len(points) < 2:
        return None, "one level only"
    verdicts = [p.get(f"{key}_within") for p in points[1:]]
    for i in range(len(points) - 1):
        if all(v == "yes" for v in verdicts[i:]):
            return points[i]["n"], f"within the error bar from N = {points[i]['n']} up"
    if verdicts[-1] == "undetermined":
        return None, "undetermined (fewer than two realisations at both of the last levels)"
    return None, f"not yet: still moving between N = {points[-2]['n']} and N = {points[-1]['n']}"


def point_columns() -> list[str]:
    cols = ["n", "realisations", "seeds", "t_h"]
    for key in METRICS:
        cols += [f"{key}_mean", f"{key}_min", f"{key}_max", f"{key}_std", f"{key}_n", f"{key}_change",
                 f"{key}_within"]
    return cols


def plot_ladder(rows, points, png, title: str = "") -> Path:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 7.5), dpi=100, layout="constrained")
    axes = fig.subplots(2, 2, sharex=True).ravel()
    for ax, key in zip(axes, METRICS):
        have = [p for p in points if p[f"{key}_mean"] is not None]
        if have:
            x = np.array([p["n"] for p in have], dtype=float)
            y = np.array([p[f"{key}_mean"] for p in have])
            yerr = np.array([[p[f"{key}_mean"] - p[f"{key}_min"] for p in have],
                             [p[f"{key}_max"] - p[f"{key}_mean"] for p in have]]).clip(min=0.0)  # round-off of mean - min
            ax.errorbar(x, y, yerr=yerr, marker="o", color="k", capsize=4, label="mean, min-max of realisations")
            for p in have:
                ax.annotate(f"{p['realisations']}", (p["n"], p[f"{key}_mean"]), textcoords="offset points",
                            xytext=(6, 4), fontsize=8, color="0.3")
        dots = [(r["n"], r[key]) for r in rows if r["t_h"] is not None and _finite(r.get(key))]
        if dots:
            ax.plot(*zip(*dots), ".", color="tab:blue", alpha=0.5, label="one realisation")
        if key == "disk_iron_fraction":
            ax.set_ylim(-0.02, max(0.35, ax.get_ylim()[1]))
        else:
            ax.set_ylim(bottom=0)
        ax.set_xscale("log")
        ns = [p["n"] for p in points] or [1000]
        ax.set_xlim(min(ns) / 1.6, max(ns) * 1.6)
        ax.set_ylabel(LABELS[key], fontsize=9)
        ax.grid(alpha=0.3, which="both")
    for ax in axes[2:]:
        ax.set_xlabel("N (particles)")
    axes[0].legend(fontsize=8)
    t = points[0]["t_h"] if points and points[0]["t_h"] is not None else None
    fig.suptitle(title or f"benz1986 default impact against resolution{f' at t = {t:g} h' if t is not None else ''}"
                 " (numbers: realisations)")
    png = Path(png)
    fig.savefig(png)
    return png


def markdown(points, t) -> str:
    """The ladder as a Markdown table (mean [min, max] over the realisations, the change from the N
    below and whether it is within the error bar) and one verdict line per measure."""
    head = ["N", "realisations", *[LABELS[k].split(" [")[0] for k in METRICS]]
    lines = [f"At t = {t:g} h." if t is not None else "", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for p in points:
        cells = [str(p["n"]), str(p["realisations"])]
        for key in METRICS:
            mean = p.get(f"{key}_mean")
            if mean is None:
                cells.append("-")
                continue
            text = f"{mean:.3g}" + (f" [{p[key + '_min']:.3g}, {p[key + '_max']:.3g}]" if p[f"{key}_n"] > 1 else "")
            if p.get(f"{key}_change") is not None:
                text += f"; change {p[key + '_change']:+.3g}, within: {p[key + '_within']}"
            cells.append(text)
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    for key in METRICS:
        lines.append(f"- {LABELS[key].split(' [')[0]}: {stops_moving(points, key)[1]}")
    return "\n".join(lines) + "\n"


def report(out, at: float | None = None, title: str = "", include=()):
    """The ladder's tables and figure from the sweeps under ``out`` and the rows of the earlier tables
    ``include`` (:func:`included_rows`); returns (runs csv, points csv, png, rows, points, the
    comparison time)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs = collect(out)
    earlier = {path: included_rows(path) for path in include}
    t = at if at is not None else common_time(runs)
    if t is None and earlier:  # nothing here has reached a time yet: the earlier tables' own
        t = min((r["t_h"] for rows in earlier.values() for r in rows if r["t_h"] is not None), default=None)
    rows = run_table(runs, t)
    have = {(r["n"], r["seed"]) for r in rows}
    for path, extra in earlier.items():
        for r in extra:
            if r["t_h"] is not None and t is not None and abs(r["t_h"] - t) > 1e-6:
                raise ValueError(f"--include {path}: its runs were compared at t = {r['t_h']:g} h, not at "
                                 f"t = {t:g} h (give --at {r['t_h']:g})")
        extra = [r for r in extra if (r["n"], r["seed"]) not in have]
        have |= {(r["n"], r["seed"]) for r in extra}
        rows += extra
    rows.sort(key=lambda r: (r["n"], r["seed"]))
    points = point_table(rows)
    runs_csv = _study().write_csv(rows, out / "resolution_ladder.csv", RUN_COLUMNS)
    points_csv = _study().write_csv(points, out / "resolution_ladder_points.csv", point_columns())
    png = plot_ladder(rows, points, out / "resolution_ladder.png", title)
    (out / "resolution_ladder.md").write_text(markdown(points, t))
    return runs_csv, points_csv, png, rows, points, t


def main(argv=None) -> int:
    from taichi_sph.params import ParameterError, parse_assignments

    ap = argparse.ArgumentParser(prog="resolution_ladder.py", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", default=",".join(map(str, LADDER_N)), help="particle numbers, comma-separated")
    ap.add_argument("--seeds", default=",".join(map(str, SEEDS)), help="realisations (placement seeds)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="benz1986 parameter of every run (e.g. t_end=12h); changes the impact")
    ap.add_argument("--out", type=Path, default=Path("sweeps/ladder"), help="ladder folder")
    ap.add_argument("--reuse", type=Path, action="append", default=[], metavar="DIR",
                    help="link completed runs under DIR with the same parameters instead of running them")
    ap.add_argument("--include", type=Path, action="append", default=[], metavar="CSV",
                    help="rows of an earlier report's resolution_ladder.csv (compared at the same time)")
    ap.add_argument("--at", type=float, default=None,
                    help="compare at this simulated time (hours; default: the latest every run reached)")
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--threads-per-run", type=int, default=None, metavar="N",
                    help="Taichi CPU threads per run (default: cores // workers)")
    ap.add_argument("--arch", choices=("cpu", "cuda", "auto"), default=None)
    ap.add_argument("--plot-only", action="store_true", help="only tabulate and plot DIR")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    try:
        from taichi_sph.sweep import check_layout

        check_layout(args.workers, args.threads_per_run)
        ns, seeds = parse_ints(args.n, "n"), parse_ints(args.seeds, "seeds")
        sets = parse_assignments(args.sets)
        ladder_sweeps(ns, seeds, sets, args.out)
    except (ValueError, ParameterError) as exc:
        print(f"resolution_ladder: error: {exc}", file=sys.stderr)
        return 2
    rc = 0
    if not args.plot_only:
        try:
            results = run_ladder(ns, seeds, sets, args.out, args.reuse, scheduler=args.scheduler,
                                 workers=args.workers, threads_per_run=args.threads_per_run, arch=args.arch,
                                 progress=not args.quiet)
        except ParameterError as exc:
            print(f"resolution_ladder: error: {exc}", file=sys.stderr)
            return 2
        rc = 0 if all(r.ok for r in results) and len(results) == len(ns) else 3
    elif args.reuse:
        reuse_runs(ns, seeds, sets, args.out, args.reuse)
    if not collect(args.out) and not args.include:
        print(f"resolution_ladder: error: no ladder sweeps (n=*/sweep.json) under {args.out}", file=sys.stderr)
        return 2
    try:
        runs_csv, points_csv, png, rows, points, t = report(args.out, args.at, include=args.include)
    except ValueError as exc:
        print(f"resolution_ladder: error: {exc}", file=sys.stderr)
        return 2
    print(f"resolution ladder at t = {t} h: {runs_csv}, {points_csv}, {png}")
    for key in METRICS:
        n, why = stops_moving(points, key)
        means = ", ".join(f"N={p['n']}: {p[key + '_mean']:.3g} [{p[key + '_min']:.3g}, {p[key + '_max']:.3g}] "
                          f"({p['realisations']})" for p in points if p[key + "_mean"] is not None)
        print(f"  {key}: {means}; {why}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
