"""Error against run time: run verification scenes over resolution and tolerance ladders.

For each scene, each integrator (and, for the adaptive ones, each tolerance) and
each resolution, one ``taichi-sph run`` subprocess (a fresh Taichi runtime, as a
user would run it) gives the scene's error metrics and its wall time (from
summary.json: the time-stepping loop, kernels compiled from the cache where
possible) and force evaluations. Writes ``--out`` (default docs/verification):

* ``DIR/errors.csv`` -- one row per run, written as each run ends; re-running the
  command skips the rows already there (``--fresh`` starts over);
* ``DIR/<scene>.png`` -- log-log error against wall seconds and against force
  evaluations, one line per integrator (tolerance ladders joined), the Pareto front
  (no other run both cheaper and more accurate) circled; for ``benz1986``, whose answer has no exact value, the disk's
  mass and iron fraction against N instead;
* ``DIR.md`` (docs/verification.md) -- the tables, the measured convergence order
  (slope of log error against log resolution, per integrator) and the plots.

``--short`` is the CI-sized ladder (two resolutions, one tolerance per integrator: a few
minutes); the default is the full report. ``--add-runs DIR ...`` adds finished
``taichi-sph run`` folders (their summary.json) as rows, e.g. 24-hour impacts made once.
Usage: ``python tools/error_vs_runtime.py [--short] [--scenes sod orbit ...] [--out DIR]``.
"""
import argparse
import csv
import json
import math
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: integrator -> tolerances (None: the integrator takes no tolerance); each run sets rtol = atol = tolerance
INTEGRATORS = {"leapfrog": [None], "pc": [None], "rkf12": [1e-3, 1e-4], "rkf45": [1e-6], "auto": [1e-3]}


@dataclass(frozen=True)
class Ladder:
    """How one scene is swept: its metrics (the first is plotted), resolution parameter and ladders."""

    metrics: tuple
    resolution: str
    short: list
    full: list
    fixed: dict = field(default_factory=dict)
    integrators: dict | None = None  # None: all of INTEGRATORS
    values_plot: bool = False  # plot the metrics' values against resolution (no exact answer to compare with)
    curves: tuple = ()  # monitor time series drawn against the finest run's (kept in the CSV's history column)


SCENES = {
    "sod": Ladder(("L1_density",), "n", [100, 200], [100, 200, 400]),
    "sedov": Ladder(("shock_radius_rel_error", "L1_density"), "n", [12, 16], [12, 16, 24]),
    "noh": Ladder(("L1_density", "post_shock_density"), "n", [12, 16], [12, 16, 20], {"t_end": 0.3}),
    "gresho": Ladder(("L1_v_phi",), "n", [16, 24], [16, 24, 32], {"t_end": 0.2}),
    "evrard": Ladder(("energy_rel_error",), "n", [8, 10], [8, 10, 12, 16], {"t_end": 0.8, "n_snapshots": 8},
                     curves=("kinetic_energy", "thermal_energy", "potential_energy", "total_energy")),
    "orbit": Ladder(("energy_error", "phase_error"), "steps_per_orbit", [100, 200], [100, 200, 400, 800],
                    {"orbits": 2}),
    "planet": Ladder(("profile_error_interior", "rms_speed_over_vesc", "profile_error_smoothed"), "n",
                     [300, 500], [600, 1000, 2000], {"t_end": 5.0}, {"leapfrog": [None], "rkf12": [1e-4]}),
    # the 24-hour impacts at the default N = 3008 are made once with `taichi-sph run` and added (--add-runs)
    "benz1986": Ladder(("disk_mass_lunar", "disk_iron_fraction", "escaping_mass_lunar", "disk_impactor_fraction"),
                       "n", [300, 400], [500, 1000], {"t_end": 24.0}, {"leapfrog": [None]}, values_plot=True),
}
FIELDS = ["scene", "integrator", "rtol", "resolution_parameter", "resolution", "metric", "error", "metrics",
          "history", "wall_time_s", "steps", "force_evaluations", "energy_conservation", "angular_momentum_conservation",
          "status", "message"]


def run_one(scene, params, workdir):
    """One run in a subprocess; returns its summary (or a failure record)."""
    out = Path(workdir) / f"{scene}-{abs(hash(json.dumps(params, sort_keys=True)))}"
    cmd = [sys.executable, "-m", "taichi_sph.cli", "run", scene, "--out", str(out), "--quiet", "--no-render"]
    for k, v in params.items():
        cmd += ["--set", f"{k}={v}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    summary_path = out / "summary.json"
    if proc.returncode != 0 or not summary_path.exists():
        return {"status": "failed", "message": (proc.stderr or proc.stdout).strip().splitlines()[-1:]}
    return json.loads(summary_path.read_text())


def metric(summary, key):
    for block in ("error", "impact"):
        value = (summary.get(block) or {}).get(key)
        if isinstance(value, (int, float)):
            return float(value)
    return math.nan


def row_of(scene, summary, integ, tol, res):
    """One CSV row from a run's summary."""
    ladder = SCENES[scene]
    ok = summary.get("status") == "completed"
    values = {k: metric(summary, k) if ok else math.nan for k in ladder.metrics}
    cons = summary.get("conservation") or {}
    history = [{k: h[k] for k in ("time",) + ladder.curves} for h in summary.get("error_history") or []] \
        if ladder.curves and ok else []
    return {"scene": scene, "integrator": integ, "rtol": tol, "resolution_parameter": ladder.resolution,
            "resolution": res, "metric": ladder.metrics[0], "error": values[ladder.metrics[0]],
            "metrics": json.dumps(values), "history": json.dumps(history), "wall_time_s": summary.get("wall_time_s", math.nan),
            "steps": summary.get("steps"), "force_evaluations": (summary.get("counters") or {}).get("force_evaluations"),
            "energy_conservation": cons.get("energy"), "angular_momentum_conservation": cons.get("angular_momentum"),
            "status": summary.get("status"), "message": summary.get("message", "")}


def row_of_run(run_dir: Path):
    """A row from a finished ``taichi-sph run`` folder (its scene, integrator, tolerance and resolution)."""
    s = json.loads((Path(run_dir) / "summary.json").read_text())
    scene, p = s["scene"], s["parameters"]
    integ = p.get("integrator", "leapfrog")
    return row_of(scene, s, integ, None if integ in ("leapfrog", "pc") else p.get("rtol"), p[SCENES[scene].resolution])


def _key(row):
    tol = row["rtol"]
    return (row["scene"], row["integrator"], None if tol in (None, "") else float(tol), int(float(row["resolution"])))


def read_rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r["history"] = r.get("history") or "[]"
        r["rtol"] = float(r["rtol"]) if r["rtol"] else None
        r["resolution"] = int(float(r["resolution"]))
        for k in ("error", "wall_time_s", "energy_conservation", "angular_momentum_conservation"):
            r[k] = float(r[k]) if r[k] not in ("", "None") else math.nan
    return rows


def write_rows(rows, path: Path):
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


def sweep(scenes, integrators, short, workdir, rows, save, log=print):
    """Run every (scene, integrator, tolerance, resolution) not yet in ``rows``; ``save(rows)`` after each."""
    done = {_key(r) for r in rows}
    for scene in scenes:
        ladder = SCENES[scene]
        chosen = {k: v for k, v in (ladder.integrators or INTEGRATORS).items() if k in integrators}
        for integ, tols in chosen.items():
            for tol in tols[:1] if short else tols:
                for res in ladder.short if short else ladder.full:
                    row_key = (scene, integ, tol, res)
                    if row_key in done:
                        continue
                    params = dict(ladder.fixed, integrator=integ, **{ladder.resolution: res})
                    if tol is not None:  # one tolerance for both: rtol = atol (atol in the state's scales)
                        params["rtol"] = params["atol"] = tol
                    row = row_of(scene, run_one(scene, params, workdir), integ, tol, res)
                    log(f"{scene:9s} {integ:9s} rtol={tol!s:7s} {ladder.resolution}={res:<6} "
                        f"{row['metric']}={row['error']:.3e} wall={row['wall_time_s']:.2f}s status={row['status']}")
                    rows.append(row)
                    done.add(row_key)
                    save(rows)
    return rows


def pareto(points):
    """Indices of points (time, error) not dominated by a faster and more accurate one."""
    keep = []
    for i, (t, e) in enumerate(points):
        if not any((t2 <= t and e2 <= e) and (t2, e2) != (t, e) for t2, e2 in points):
            keep.append(i)
    return keep


def convergence_order(rows):
    """Slope of log(error) against log(resolution) (sign flipped so a falling error is positive)."""
    pts = [(math.log(r["resolution"]), math.log(r["error"])) for r in rows if r["error"] and r["error"] > 0]
    if len(pts) < 2:
        return math.nan
    xs, ys = zip(*pts)
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    return -sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx if sxx else math.nan


def _label(integ, tol):
    return integ if tol is None else f"{integ} rtol={tol:g}"


def _configs(sel):
    return sorted({(r["integrator"], r["rtol"]) for r in sel}, key=str)


def plot(rows, scene, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ladder = SCENES[scene]
    sel = [r for r in rows if r["scene"] == scene and r["error"] == r["error"]]
    if ladder.values_plot:
        fig, axes = plt.subplots(1, 2, figsize=(9.6, 4.0))
        for ax, key in zip(axes, ladder.metrics[:2]):
            for integ, tol in _configs(sel):
                pts = sorted((r["resolution"], json.loads(r["metrics"])[key]) for r in sel
                             if (r["integrator"], r["rtol"]) == (integ, tol))
                ax.plot(*zip(*pts), "o-", label=_label(integ, tol))
            ax.set_xscale("log")
            ax.set_xlabel(ladder.resolution)
            ax.set_ylabel(key)
            ax.legend(fontsize=7)
        fig.suptitle(f"{scene}: the answer against resolution")
    else:
        sel = [r for r in sel if r["error"] > 0]
        if not sel:
            return None
        fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.4))
        for ax, cost, xlabel in ((axes[0], "wall_time_s", "wall time [s]"),
                                 (axes[1], "force_evaluations", "force evaluations")):
            for integ, tol in _configs(sel):
                pts = sorted((float(r[cost]), r["error"]) for r in sel if (r["integrator"], r["rtol"]) == (integ, tol))
                ax.plot(*zip(*pts), "o-", label=_label(integ, tol))
            front = pareto([(float(r[cost]), r["error"]) for r in sel])
            ax.scatter([float(sel[i][cost]) for i in front], [sel[i]["error"] for i in front], s=160,
                       facecolors="none", edgecolors="k", label="Pareto front")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(xlabel)
            ax.set_ylabel(sel[0]["metric"])
            ax.legend(fontsize=7)
        fig.suptitle(f"{scene}: error against run time (left) and against force evaluations (right)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def curve_deviations(sel, keys):
    """Per run: max over the curves and output times of |q(t) - q_finest(t)| / max |q_finest|, against the
    finest run of the same integrator and tolerance (the "converged run"); None for the finest itself."""
    out = {}
    for integ, tol in _configs(sel):
        runs = sorted((r for r in sel if (r["integrator"], r["rtol"]) == (integ, tol) and json.loads(r["history"])),
                      key=lambda r: r["resolution"])
        if len(runs) < 2:
            continue
        ref = json.loads(runs[-1]["history"])
        scale = max(abs(h[k]) for h in ref for k in keys)
        for r in runs[:-1]:
            hist = json.loads(r["history"])
            out[id(r)] = max(abs(a[k] - b[k]) for a, b in zip(hist, ref) for k in keys) / scale
    return out


def plot_curves(rows, scene, path):
    """The monitor's time series (e.g. Evrard's energies) of the leapfrog runs, one line style per resolution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = SCENES[scene].curves
    sel = sorted((r for r in rows if r["scene"] == scene and r["integrator"] == "leapfrog"
                  and json.loads(r["history"])), key=lambda r: r["resolution"])
    if not sel:
        return None
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for j, r in enumerate(sel):
        hist = json.loads(r["history"])
        t = [h["time"] for h in hist]
        for c, k in enumerate(keys):
            ax.plot(t, [h[k] for h in hist], color=f"C{c}", alpha=0.35 + 0.65 * (j + 1) / len(sel),
                    ls="-" if j == len(sel) - 1 else "--", label=k if j == len(sel) - 1 else None)
    ax.set_xlabel("t")
    ax.set_ylabel("energy")
    ax.set_title(f"{scene}, leapfrog: energies; dashed n = {', '.join(str(r['resolution']) for r in sel[:-1])}, "
                 f"solid n = {sel[-1]['resolution']}", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _fmt(x):
    return "" if x is None or x != x else f"{x:.3g}"


def write_report(rows, out: Path, command: str, notes: str = ""):
    """docs/verification.md (next to the folder ``out`` that holds the CSV and the plots)."""
    report = out.with_suffix(".md")
    lines = ["# Verification: error against run time", "", f"Made by `{command}` (CSV: [{out.name}/errors.csv]"
             f"({out.name}/errors.csv)). Wall times are the time-stepping loop on this machine's CPU "
             "backend (f64), kernels from the offline cache.", ""]
    if notes:
        lines += [notes, ""]
    for scene in dict.fromkeys(r["scene"] for r in rows):
        ladder = SCENES[scene]
        sel = sorted((r for r in rows if r["scene"] == scene),
                     key=lambda r: (str(r["integrator"]), str(r["rtol"]), r["resolution"]))
        pngs = [plot(rows, scene, out / f"{scene}.png")]
        if ladder.curves:
            pngs.append(plot_curves(rows, scene, out / f"{scene}_curves.png"))
        lines += [f"## {scene}", ""]
        lines += [f"![{scene}]({out.name}/{png.name})\n" for png in pngs if png]
        deviation = curve_deviations(sel, ladder.curves) if ladder.curves else {}
        extra = ["curves vs finest"] if ladder.curves else []
        lines += ["| integrator | rtol | " + ladder.resolution + " | " + " | ".join(list(ladder.metrics) + extra)
                  + " | wall s | steps | force evals | energy cons. | ang. mom. cons. | status |",
                  "|" + "---|" * (10 + len(ladder.metrics) + len(extra) - 1)]
        for r in sel:
            values = json.loads(r["metrics"])
            cells = [_fmt(values[k]) for k in ladder.metrics] + ([_fmt(deviation.get(id(r)))] if extra else [])
            lines.append(f"| {r['integrator']} | {r['rtol'] or ''} | {r['resolution']} | "
                         + " | ".join(cells)
                         + f" | {r['wall_time_s']:.1f} | {r['steps']} | {r['force_evaluations']} | "
                         f"{_fmt(r['energy_conservation'])} | {_fmt(r['angular_momentum_conservation'])} | {r['status']} |")
        if not ladder.values_plot:
            orders = [f"{_label(i, t)}: {convergence_order([r for r in sel if (r['integrator'], r['rtol']) == (i, t)]):.2f}"
                      for i, t in dict.fromkeys((r["integrator"], r["rtol"]) for r in sel)]
            lines += ["", f"Measured convergence order of {ladder.metrics[0]} (slope of log error against log "
                      f"{ladder.resolution}): " + "; ".join(orders)]
        lines.append("")
    report.write_text("\n".join(lines) + "\n")
    return report


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--short", action="store_true", help="the CI-sized ladders")
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    ap.add_argument("--integrators", nargs="+", default=list(INTEGRATORS), choices=list(INTEGRATORS))
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "verification",
                    help="folder for errors.csv and the plots; the report is OUT.md")
    ap.add_argument("--add-runs", nargs="+", type=Path, default=[], metavar="RUN_DIR",
                    help="finished `taichi-sph run` folders to add as rows")
    ap.add_argument("--notes", type=Path, help="a Markdown file whose text goes at the top of the report")
    ap.add_argument("--fresh", action="store_true", help="ignore the rows already in OUT/errors.csv")
    args = ap.parse_args(argv)
    csv_path = args.out / "errors.csv"
    rows = [] if args.fresh else read_rows(csv_path)
    added = [row_of_run(d) for d in args.add_runs]
    rows = [r for r in rows if _key(r) not in {_key(a) for a in added}] + added
    with tempfile.TemporaryDirectory() as work:
        rows = sweep(args.scenes, args.integrators, args.short, work, rows, lambda rs: write_rows(rs, csv_path))
    write_rows(rows, csv_path)
    command = "python tools/error_vs_runtime.py " + " ".join(argv if argv is not None else sys.argv[1:])
    report = write_report(rows, args.out, command, args.notes.read_text() if args.notes else "")
    print(f"report: {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
