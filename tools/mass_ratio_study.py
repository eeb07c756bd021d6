"""The seed's mass-ratio study: ``benz1986`` over impactor/target mass ratios, in series, numerics and realisations.

Benz, Slattery & Cameron (1986, Icarus 66, 515; 1987, Icarus 71, 30) found three regimes of the
outcome against the mass ratio (shaded in the plot):

* below 0.12: the impactor's core hits the Earth a second time and the disk is iron-rich;
* 0.12-0.16: more than 1.5 lunar masses of iron-poor material end up in orbit;
* above 0.17: less than 0.5 lunar masses in orbit.

The study is the product of

* series: the collision's orbit at a fixed impact parameter (``b=0.7``: its angular momentum then
  grows with the impactor's mass) or at a fixed total angular momentum (``L_total=1.0``,
  ``L_total=1.2``, in L_EM: the scene solves the two-body orbit for b);
* numerics: ``modern`` (the scene's defaults) and ``seed`` (``--set numerics=seed``: Benz 1986's
  exponential kernel, fixed h, Monaghan-Gingold viscosity without Balsara, rkf12/pc);
* realisations: ``seed=0,1,2`` (the random particle placement of both planets);
* mass ratios (default 9 in 0.08-0.24).

    python tools/mass_ratio_study.py --out sweeps/mass_ratio --workers 1        # the whole study (162 runs)
    python tools/mass_ratio_study.py --out sweeps/mass_ratio --series L_total=1.0 --numerics modern \\
        --ratios 0.1,0.14,0.16,0.2 --seeds 0,1,2 --workers 1                     # one series, 4 ratios, 3 seeds
    python tools/mass_ratio_study.py --out sweeps/mass_ratio --plot-only        # re-plot whatever is there
    python tools/mass_ratio_study.py --out DIR --plot-only --include OLD/mass_ratio_study.csv   # with earlier runs
    python tools/mass_ratio_study.py --out sweeps/mass_ratio --scheduler tcp://host:8786   # on a Dask cluster

Layout: one :func:`taichi_sph.sweep.run_sweep` over ``mass_ratio`` per (series, numerics,
realisation), in ``DIR/<series>/<numerics>/seed=<k>/`` (its sweep.json, sweep.csv and
``runs/mass_ratio=<q>/``); they run in the order series, numerics, realisation, ratio as given on the
command line. Every sweep is resumable: re-run the same command after an interruption. A selection
(``--series``, ``--numerics``, ``--seeds``, ``--ratios``) runs part of the study; the report always
covers every run found under DIR that matches the selection options given explicitly (all of them
with ``--plot-only`` and no selection).

Outputs, from all sweeps found under DIR:

* ``DIR/mass_ratio_study.csv``: one row per run (series, numerics, seed, mass ratio, N, the run's
  simulated time, the collision's total angular momentum, the outcome measures and whether the run
  falls in the seed's regime, by either disk criterion);
* ``DIR/mass_ratio_points.csv``: one row per (series, numerics, N, t_end, mass ratio): the number of
  realisations and, per measure, their mean, minimum, maximum and sample standard deviation;
* ``DIR/mass_ratio_points.md``: the main measures of the points as a Markdown table;
* ``DIR/mass_ratio_study.png``: mean per point with the min-max range of the realisations as the
  error bar (with 3 realisations a standard deviation says little more than the range; the CSV
  has both), the individual realisations as faint dots, the seed's regimes shaded, both disk
  criteria, every series and numerics.

Outcome measures (``summary.json``'s ``impact`` block, :mod:`taichi_sph.analysis.impact`): the disk
by the equivalent-circular-orbit rule (Canup 2004, Icarus 168, 433: a bound particle is in the disk
when a_eq = h^2 / (G M_p) > R_p, h its specific angular momentum about the planet of mass M_p and
radius R_p; step 3 of :mod:`taichi_sph.analysis.impact`) and by the periapsis rule (``*_periapsis``:
the two-body orbit's periapsis q = a (1 - e) = a_eq / (1 + e) lies outside R_p, the seed's "never
collides with the Earth again"); the largest self-bound clump on a bound orbit, the escaping mass
(orbital energy v^2/2 - G M_p / r >= 0 about the planet) and the bound (planet + disk) angular momentum.

"Falls in the seed's regime" (``matches_seed``; ``matches_seed_periapsis`` with the periapsis
disk) is read as: below 0.12 a disk iron fraction above the bodies' bulk iron fraction
(``core_fraction``, 0.3 by default); 0.12-0.16 a disk of more than 1.5 lunar masses with an iron
fraction below it; above 0.17 less than 0.5 lunar masses in orbit; 0.16-0.17 is not classified.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

SCENE = "benz1986"
RATIO_RANGE = (0.08, 0.24)
DEFAULT_COUNT = 9
MIN_COUNT = 7
#: The study's series (``key=value`` of the orbit), numerics presets and realisations.
SERIES = ("b=0.7", "L_total=1.0", "L_total=1.2")
SERIES_KEYS = ("b", "L_total")
NUMERICS = ("modern", "seed")
SEEDS = (0, 1, 2)
#: Parameters the study sets itself (not allowed in --set).
OWN_PARAMETERS = ("mass_ratio", "b", "L_total", "numerics", "seed")

#: Outcome measures of a run (sweep.csv / summary.json ``impact`` keys) and the extra columns.
METRICS = ("disk_mass_lunar", "disk_mass_lunar_periapsis", "disk_iron_fraction", "disk_iron_fraction_periapsis",
           "disk_impactor_fraction", "escaping_mass_lunar", "largest_clump_mass_lunar",
           "largest_escaping_clump_mass_lunar", "angular_momentum_LEM", "planet_mass_earth", "planet_radius_earth")
#: Measures averaged per point (also the collision's initial angular momentum).
POINT_METRICS = ("L_initial_LEM", *METRICS)
#: (low, high, label, colour) of the seed's regimes; 0.16-0.17 lies between them.
REGIMES = (
    (-math.inf, 0.12, "< 0.12: iron-rich disk after a second collision", "tab:red"),
    (0.12, 0.16, "0.12-0.16: > 1.5 M_Moon of iron-poor material in orbit", "tab:green"),
    (0.17, math.inf, "> 0.17: < 0.5 M_Moon in orbit", "tab:blue"),
)
RUN_COLUMNS = ("series", "numerics", "seed", "mass_ratio", "n_particles", "t_end_h", "L_initial_LEM", *METRICS,
               "seed_regime", "matches_seed", "matches_seed_periapsis", "status", "run", "message", "source")
SERIES_COLOURS = {"b=0.7": "k", "L_total=1.0": "tab:orange", "L_total=1.2": "tab:purple"}
EXTRA_COLOURS = ("tab:brown", "tab:cyan", "tab:olive", "tab:pink", "tab:gray")
NUMERICS_STYLE = {"modern": ("o", "-"), "seed": ("s", "--")}


# ----------------------------------------------------------------- the selection
def ratios(count: int = DEFAULT_COUNT, low: float = RATIO_RANGE[0], high: float = RATIO_RANGE[1]) -> list[float]:
    """``count`` mass ratios evenly in [low, high] (the full study: at least MIN_COUNT)."""
    if count < MIN_COUNT:
        raise ValueError(f"--count {count}: the study needs at least {MIN_COUNT} mass ratios (or --ratios Q1,Q2,...)")
    return [float(f"{r:.10g}") for r in np.linspace(low, high, count)]


def parse_ratios(text: str) -> list[float]:
    """``"0.1,0.14"`` -> [0.1, 0.14] (a selected subset: any number of ratios, each in (0, 1])."""
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"--ratios {text!r}: expected numbers separated by commas") from None
    if not values or any(not (0.0 < v <= 1.0) for v in values):
        raise ValueError(f"--ratios {text!r}: expected mass ratios in (0, 1]")
    return [float(f"{v:.10g}") for v in values]


def parse_series(text: str) -> list[str]:
    """``"b=0.7,L_total=1.0"`` -> ["b=0.7", "L_total=1.0"] (each ``b=...`` or ``L_total=...``)."""
    out = []
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        key, _, value = item.partition("=")
        if key not in SERIES_KEYS:
            raise ValueError(f"--series {item!r}: expected b=VALUE or L_total=VALUE (L_EM)")
        try:
            float(value)
        except ValueError:
            raise ValueError(f"--series {item!r}: {value!r} is not a number") from None
        out.append(f"{key}={value}")
    if not out:
        raise ValueError("--series: no series given")
    return out


def parse_numerics(text: str) -> list[str]:
    out = [s.strip() for s in text.split(",") if s.strip()]
    bad = [s for s in out if s not in NUMERICS]
    if bad or not out:
        raise ValueError(f"--numerics {text!r}: expected a list of {', '.join(NUMERICS)}")
    return out


def parse_seeds(text: str) -> list[int]:
    try:
        out = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise ValueError(f"--seeds {text!r}: expected integers separated by commas") from None
    if not out or any(s < 0 for s in out):
        raise ValueError(f"--seeds {text!r}: expected non-negative integers")
    return out


def series_value(series: str) -> tuple[str, float]:
    key, _, value = series.partition("=")
    return key, float(value)


def sweep_dir(out, series: str, numerics: str, seed: int) -> Path:
    """Where one (series, numerics, realisation) sweep over the mass ratios lives."""
    return Path(out) / series / numerics / f"seed={seed}"


def study_sweeps(series, numerics, seeds, values, sets=None, out="sweeps/mass_ratio"):
    """The sweeps of a selection, in run order: (folder, grid, sets) each."""
    sets = dict(sets or {})
    own = [k for k in OWN_PARAMETERS if k in sets]
    if own:
        raise ValueError(f"--set {own[0]}: the study sets {', '.join(OWN_PARAMETERS)} itself "
                         "(use --series, --numerics, --seeds, --ratios)")
    plan = []
    for s in series:
        key, value = s.partition("=")[::2]
        for num in numerics:
            for k in seeds:
                plan.append((sweep_dir(out, s, num, k), {"mass_ratio": list(values)},
                             {**sets, key: value, "numerics": num, "seed": str(k)}))
    return plan


def run_sweeps(plan, before=None, **sweep_kwargs):
    """Run (or resume) the sweeps of ``plan`` ((folder, grid, sets) each) one after another, every
    point checked against the scene first (ParameterError before anything runs); ``before()`` is
    called between the check and the first run. Returns the :class:`taichi_sph.sweep.SweepResult`
    of each sweep run (stops after an interrupted one)."""
    from taichi_sph.sweep import plan_sweep, run_sweep

    for folder, grid, st in plan:
        plan_sweep(SCENE, grid, st, folder)
    if before is not None:
        before()
    results = []
    for folder, grid, st in plan:
        res = run_sweep(SCENE, grid, sets=st, out=folder, **sweep_kwargs)
        results.append(res)
        if res.interrupted:
            break
    return results


def run_study(series, numerics, seeds, values, sets=None, out="sweeps/mass_ratio", **sweep_kwargs):
    """Run (or resume) the selection's sweeps (:func:`study_sweeps`, :func:`run_sweeps`)."""
    return run_sweeps(study_sweeps(series, numerics, seeds, values, sets, out), **sweep_kwargs)


# ------------------------------------------------------------------- the tables
def regime(q: float) -> str:
    """The seed's regime of a mass ratio: "< 0.12", "0.12-0.16", "> 0.17" or "0.16-0.17" (between them)."""
    if q < 0.12:
        return "< 0.12"
    if q <= 0.16:
        return "0.12-0.16"
    return "> 0.17" if q > 0.17 else "0.16-0.17"


def _finite(v):
    return v is not None and isinstance(v, (int, float)) and math.isfinite(v)


def matches_seed(q: float, row: dict, bulk_iron: float = 0.3, criterion: str = "a_eq"):
    """True/False where the seed states an outcome for this ratio, None where not (or no data).

    ``criterion``: ``a_eq`` reads ``disk_mass_lunar`` / ``disk_iron_fraction``, ``periapsis`` their
    ``*_periapsis`` columns.
    """
    suffix = "_periapsis" if criterion == "periapsis" else ""
    disk, iron = row.get("disk_mass_lunar" + suffix), row.get("disk_iron_fraction" + suffix)
    if q < 0.12:
        return bool(iron > bulk_iron) if _finite(iron) else None
    if q <= 0.16:
        if not _finite(disk):
            return None
        return bool(disk > 1.5 and _finite(iron) and iron < bulk_iron)
    if q > 0.17:
        return bool(disk < 0.5) if _finite(disk) else None
    return None


def _float(text):
    try:
        v = float(text)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def history_at(summary: dict, t: float | None) -> dict | None:
    """The ``impact_history`` entry of a summary.json at time ``t`` (hours; None: the last one), or
    None if the run has none within 1e-6 h of it (the history holds the measures at every snapshot)."""
    hist = (summary or {}).get("impact_history") or []
    if not hist:
        return None
    if t is None:
        return hist[-1]
    best = min(hist, key=lambda e: abs(float(e.get("time", math.inf)) - t))
    return best if abs(float(best.get("time", math.inf)) - t) < 1e-6 else None


def _summary_extras(rundir: Path, at: float | None = None) -> dict:
    """From a run's summary.json: its simulated time (h) and the collision's total angular momentum
    (L_EM); with ``at``, also the measures at that time (``"at"``: None if the run never reached it)."""
    try:
        summary = json.loads((rundir / "summary.json").read_text())
    except (OSError, ValueError):
        return {"at": None} if at is not None else {}
    out = {}
    if _finite(summary.get("t")):
        out["t_end_h"] = float(summary["t"])  # the planetary time unit is the hour
    if at is not None:
        out["at"] = history_at(summary, at)
    diags = summary.get("diagnostics") or []
    if diags and isinstance(diags[0], dict) and diags[0].get("angular_momentum") is not None:
        from taichi_sph.units import L_EM, PLANETARY

        L = float(np.linalg.norm(np.asarray(diags[0]["angular_momentum"], dtype=float)))
        out["L_initial_LEM"] = L * PLANETARY.angular_momentum / L_EM
    return out


def find_sweeps(out) -> list[Path]:
    """Every folder under ``out`` (``out`` included) that holds a sweep.csv."""
    out = Path(out)
    return sorted(p.parent for p in out.rglob("sweep.csv"))


def _labels(folder: Path, row: dict) -> dict:
    """series / numerics / seed of a sweep's row: its grid columns, else sweep.json's sets, else the
    scene's defaults (b = 0.7, modern, seed 0)."""
    try:
        sets = json.loads((folder / "sweep.json").read_text()).get("sets", {})
    except (OSError, ValueError):
        sets = {}
    merged = {**sets, **{k: v for k, v in row.items() if v not in (None, "")}}
    if merged.get("L_total") not in (None, "", "None"):
        series = f"L_total={merged['L_total']}"
    else:
        series = f"b={merged['b']}" if merged.get("b") not in (None, "", "None") else "b=0.7"
    return {"series": _series_name(series), "numerics": str(merged.get("numerics") or "modern"),
            "seed": int(float(merged.get("seed") or 0))}


def _series_name(series: str) -> str:
    """One spelling per series: ``L_total=1`` and ``L_total=1.0`` are the same one (``L_total=1.0``)."""
    key, value = series_value(series)
    text = f"{value:g}"
    return f"{key}={text if '.' in text or 'e' in text else text + '.0'}"


def study_table(out, bulk_iron: float = 0.3, selection: dict | None = None, at: float | None = None) -> list[dict]:
    """One row per run of every sweep under ``out`` (restricted to ``selection``: keys series,
    numerics, seeds, ratios, each a list or None for all), sorted by series, numerics, ratio, seed.

    The measures are the runs' final ones, or with ``at`` (hours) those of their ``impact_history``
    at that time (``t_end_h`` is then ``at``; a completed run that never reached it gets status
    ``not at t`` and no measures), so that runs of different lengths can be compared at one time."""
    selection = selection or {}
    rows = []
    for folder in find_sweeps(out):
        with open(folder / "sweep.csv", newline="") as f:
            records = list(csv.DictReader(f))
        if records and "mass_ratio" not in records[0]:
            continue  # not a mass-ratio sweep
        for r in records:
            q = float(r["mass_ratio"])
            row = {**_labels(folder, r), "mass_ratio": q, **{k: _float(r.get(k)) for k in METRICS}}
            row["n_particles"] = _float(r.get("n_particles"))
            row["n_particles"] = int(row["n_particles"]) if row["n_particles"] is not None else None
            run = folder / "runs" / r.get("run", "")
            row.update({"t_end_h": None, "L_initial_LEM": None, **_summary_extras(run, at)})
            done = r.get("status") == "completed"
            if at is not None and done:
                entry = row.pop("at")
                row.update({k: (float(entry[k]) if entry and _finite(entry.get(k)) else None) for k in METRICS})
                row["t_end_h"] = float(at) if entry else row["t_end_h"]
                done = entry is not None
                r = {**r, "status": "completed" if done else "not at t"}
            row.pop("at", None)
            _classify(row, done, bulk_iron)
            row["status"], row["message"] = r.get("status", ""), r.get("message", "")
            row["run"] = os.path.relpath(run, out)
            row["source"] = ""
            if _selected(row, selection):
                rows.append(row)
    return sorted(rows, key=_row_order)


def _classify(row: dict, done: bool, bulk_iron: float) -> None:
    """The seed's regime of the row's ratio and whether a completed run falls in it (both criteria)."""
    q = row["mass_ratio"]
    row["seed_regime"] = regime(q)
    row["matches_seed"] = matches_seed(q, row, bulk_iron) if done else None
    row["matches_seed_periapsis"] = matches_seed(q, row, bulk_iron, "periapsis") if done else None


def _row_order(row: dict) -> tuple:
    return row["series"], row["numerics"], row["mass_ratio"], row["seed"]


def _run_key(row: dict) -> tuple:
    t = None if row["t_end_h"] is None else round(row["t_end_h"], 6)
    return row["series"], row["numerics"], row["seed"], round(row["mass_ratio"], 9), row["n_particles"], t


def read_included(path: Path, columns) -> list[dict]:
    """The records of a table given to ``--include``; ValueError (naming the file) if it cannot be
    read, is empty or lacks one of ``columns``."""
    try:
        with open(path, newline="") as f:
            records = list(csv.DictReader(f))
    except OSError as exc:
        raise ValueError(f"--include {path}: {exc.strerror}") from None
    if not records:
        raise ValueError(f"--include {path}: no runs in it")
    missing = [c for c in columns if c not in records[0]]
    if missing:
        raise ValueError(f"--include {path}: not a table of this tool (no column {', '.join(missing)})")
    return records


def included_rows(path, bulk_iron: float = 0.3, selection: dict | None = None) -> list[dict]:
    """The per-run rows of an earlier report's ``*_study.csv`` (runs whose folders are no longer at
    hand), restricted to ``selection``; ``source`` names the file. The regime columns are worked out
    again from the measures."""
    path = Path(path)
    records = read_included(path, ("series", "numerics", "seed", "mass_ratio", "status"))
    rows = []
    for r in records:
        n = _float(r.get("n_particles"))
        row = {"series": _series_name(r["series"]), "numerics": r["numerics"], "seed": int(float(r["seed"])),
               "mass_ratio": float(r["mass_ratio"]), "n_particles": None if n is None else int(n),
               "t_end_h": _float(r.get("t_end_h")), "L_initial_LEM": _float(r.get("L_initial_LEM")),
               **{k: _float(r.get(k)) for k in METRICS}, "status": r["status"], "run": r.get("run", ""),
               "message": r.get("message", ""), "source": r.get("source") or path.name}
        _classify(row, row["status"] == "completed", bulk_iron)
        if _selected(row, selection or {}):
            rows.append(row)
    return rows


def _selected(row: dict, selection: dict) -> bool:
    if selection.get("series") is not None and row["series"] not in {_series_name(s) for s in selection["series"]}:
        return False
    if selection.get("numerics") is not None and row["numerics"] not in selection["numerics"]:
        return False
    if selection.get("seeds") is not None and row["seed"] not in selection["seeds"]:
        return False
    if selection.get("ratios") is not None and not any(abs(row["mass_ratio"] - q) < 1e-9
                                                       for q in selection["ratios"]):
        return False
    return True


def point_table(rows: list[dict], bulk_iron: float = 0.3) -> list[dict]:
    """Mean, min, max and sample std (ddof = 1; 0 for one realisation) of every measure over the
    completed realisations of each (series, numerics, N, t_end, mass ratio)."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if r["status"] != "completed":
            continue
        t = None if r["t_end_h"] is None else round(r["t_end_h"], 6)
        groups.setdefault((r["series"], r["numerics"], r["n_particles"], t, r["mass_ratio"]), []).append(r)
    out = []
    for (series, num, n, t, q), members in sorted(groups.items(), key=lambda kv: tuple(str(x) for x in kv[0][:2])
                                                  + tuple(-1 if x is None else x for x in kv[0][2:])):
        p = {"series": series, "numerics": num, "n_particles": n, "t_end_h": t, "mass_ratio": q,
             "realisations": len(members), "seeds": " ".join(str(m["seed"]) for m in members)}
        for key in POINT_METRICS:
            vals = np.array([m[key] for m in members if _finite(m[key])], dtype=float)
            p[f"{key}_n"] = len(vals)
            if len(vals):
                p[f"{key}_mean"], p[f"{key}_min"], p[f"{key}_max"] = vals.mean(), vals.min(), vals.max()
                p[f"{key}_std"] = vals.std(ddof=1) if len(vals) > 1 else 0.0
            else:
                p[f"{key}_mean"] = p[f"{key}_min"] = p[f"{key}_max"] = p[f"{key}_std"] = None
        means = {k: p[f"{k}_mean"] for k in METRICS}
        p["seed_regime"] = regime(q)
        p["matches_seed"] = matches_seed(q, means, bulk_iron)
        p["matches_seed_periapsis"] = matches_seed(q, means, bulk_iron, "periapsis")
        p["realisations_matching"] = sum(bool(m["matches_seed"]) for m in members)
        p["realisations_matching_periapsis"] = sum(bool(m["matches_seed_periapsis"]) for m in members)
        out.append(p)
    return out


def point_columns() -> list[str]:
    cols = ["series", "numerics", "n_particles", "t_end_h", "mass_ratio", "realisations", "seeds"]
    for key in POINT_METRICS:
        cols += [f"{key}_mean", f"{key}_min", f"{key}_max", f"{key}_std", f"{key}_n"]
    return cols + ["seed_regime", "matches_seed", "matches_seed_periapsis", "realisations_matching",
                   "realisations_matching_periapsis"]


def write_csv(rows: list[dict], path, columns) -> Path:
    """Atomically: a temporary file in the same folder, then renamed."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    with os.fdopen(fd, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for row in rows:
            w.writerow({k: "" if row.get(k) is None else row.get(k) for k in columns})
    os.replace(tmp, path)
    return path


# ------------------------------------------------------------------------ the plot
PANELS = (
    ("disk_mass_lunar", r"disk mass, circular-orbit rule [$M_\mathrm{Moon}$]"),
    ("disk_mass_lunar_periapsis", r"disk mass, periapsis rule [$M_\mathrm{Moon}$]"),
    ("disk_iron_fraction", "disk iron fraction (solid: circular-orbit, open: periapsis)"),
    ("largest_clump_mass_lunar", r"largest bound orbiting clump [$M_\mathrm{Moon}$]"),
    ("escaping_mass_lunar", r"escaping mass [$M_\mathrm{Moon}$]"),
    ("L_initial_LEM", r"collision's angular momentum (filled) and bound (open) [$L_\mathrm{EM}$]"),
)
#: The second quantity drawn (open markers, dotted) in a panel.
PANEL_SECOND = {"disk_iron_fraction": "disk_iron_fraction_periapsis", "L_initial_LEM": "angular_momentum_LEM"}


def _colour(series: str, known: list[str]) -> str:
    if series in SERIES_COLOURS:
        return SERIES_COLOURS[series]
    extra = [s for s in known if s not in SERIES_COLOURS]
    return EXTRA_COLOURS[extra.index(series) % len(EXTRA_COLOURS)]


def plot_study(rows: list[dict], points: list[dict], png, title: str = "", bulk_iron: float = 0.3) -> Path:
    """The six panels of the study against mass ratio: mean and min-max of the realisations per point,
    each realisation a faint dot, the seed's regimes shaded, failed or missing runs as red crosses."""
    from matplotlib.figure import Figure  # the Agg canvas; no pyplot, no display

    q_all = [r["mass_ratio"] for r in rows]
    lo = min(q_all + [RATIO_RANGE[0]]) - 0.01
    hi = max(q_all + [RATIO_RANGE[1]]) + 0.01
    curves = sorted({(p["series"], p["numerics"], p["n_particles"], p["t_end_h"]) for p in points},
                    key=lambda c: tuple(str(x) for x in c))
    known = sorted({c[0] for c in curves})
    fig = Figure(figsize=(13, 12), dpi=100, layout="constrained")
    axes = fig.subplots(3, 2, sharex=True).ravel()
    done = [r for r in rows if r["status"] == "completed"]
    for ax, (key, label) in zip(axes, PANELS):
        for r_lo, r_hi, name, color in REGIMES:
            ax.axvspan(max(r_lo, lo), min(r_hi, hi), color=color, alpha=0.10, lw=0, label=name)
        for j, curve in enumerate(curves):
            series, num, n, t = curve
            colour = _colour(series, known)
            marker, ls = NUMERICS_STYLE.get(num, ("^", "-."))
            dx = (j - (len(curves) - 1) / 2) * 0.0015  # side by side, not on top of each other
            pts = [p for p in points if (p["series"], p["numerics"], p["n_particles"], p["t_end_h"]) == curve]
            for k2, filled in ((PANEL_SECOND.get(key), False), (key, True)):  # the filled one on top
                if k2 is None:
                    continue
                have = [p for p in pts if p[f"{k2}_mean"] is not None]
                if not have:
                    continue
                x = np.array([p["mass_ratio"] for p in have]) + dx
                y = np.array([p[f"{k2}_mean"] for p in have])
                yerr = np.array([[p[f"{k2}_mean"] - p[f"{k2}_min"] for p in have],
                                 [p[f"{k2}_max"] - p[f"{k2}_mean"] for p in have]]).clip(min=0.0)  # round-off of mean - min
                nreal = "/".join(sorted({str(p["realisations"]) for p in have}))
                lab = (f"{series.replace('L_total', 'L').replace('=', ' = ')}{' L_EM' if 'L_total' in series else ''}"
                       f", {num} numerics, N={n}, {t:g} h ({nreal} real.)") if filled else None
                ax.errorbar(x, y, yerr=yerr, marker=marker, ls=ls if filled else ":", color=colour, capsize=3,
                            mfc=colour if filled else "white", ms=5 if filled else 9, lw=1.4, label=lab)
                indiv = [(r["mass_ratio"] + dx, r[k2]) for r in done
                         if (r["series"], r["numerics"], r["n_particles"]) == curve[:3] and _finite(r[k2])
                         and (r["t_end_h"] is None or t is None or abs(r["t_end_h"] - t) < 1e-6)]
                if indiv:
                    ix, iy = zip(*indiv)
                    ax.plot(ix, iy, ".", color=colour, alpha=0.35, ms=5)
        failed = [r["mass_ratio"] for r in rows if r["status"] == "failed"]
        if failed:
            ax.plot(failed, [0.0] * len(failed), "x", color="tab:red", ms=9, label="failed run")
        missing = [r["mass_ratio"] for r in rows if r["status"] not in ("completed", "failed")]
        if missing:
            ax.plot(missing, [0.0] * len(missing), "+", color="0.5", ms=7, label="planned, not run (or not at t)")
        if key.startswith("disk_mass"):
            ax.axhline(1.5, color="tab:green", ls="--", lw=1)
            ax.axhline(0.5, color="tab:blue", ls="--", lw=1)
        if key == "disk_iron_fraction":
            ax.axhline(bulk_iron, color="0.4", ls=":", lw=1, label=f"bulk iron fraction {bulk_iron:g}")
            ax.set_ylim(-0.02, 1.02)
        elif key == "L_initial_LEM":
            ax.axhline(1.0, color="0.4", ls=":", lw=1)
            ax.set_ylim(bottom=0)
        else:
            ax.set_ylim(bottom=0)
        ax.set_xlim(lo, hi)
        ax.set_ylabel(label, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[-2:]:
        ax.set_xlabel("impactor / target mass ratio")
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="outside lower center", ncol=2, fontsize=9)
    fig.suptitle(title or "benz1986: outcome against mass ratio (Benz, Slattery & Cameron 1986 regimes shaded); "
                 "mean and min-max of the realisations")
    png = Path(png)
    fig.savefig(png)
    return png


#: The columns of the Markdown table: (measure, heading).
MARKDOWN_MEASURES = (
    ("L_initial_LEM", "L_total (L_EM)"), ("disk_mass_lunar", "disk, a_eq rule (M_moon)"),
    ("disk_mass_lunar_periapsis", "disk, periapsis rule (M_moon)"), ("disk_iron_fraction", "disk iron fraction"),
    ("largest_clump_mass_lunar", "largest orbiting clump (M_moon)"), ("escaping_mass_lunar", "escaping (M_moon)"),
    ("angular_momentum_LEM", "bound L (L_EM)"),
)


def _cell(p: dict, key: str) -> str:
    mean = p.get(f"{key}_mean")
    if mean is None:
        return "-"
    if p.get(f"{key}_n", 0) < 2:
        return f"{mean:.2f}"
    return f"{mean:.2f} [{p[f'{key}_min']:.2f}, {p[f'{key}_max']:.2f}]"


def markdown_table(points: list[dict]) -> str:
    """The points as a Markdown table: mean [min, max] over the realisations (one value where one)."""
    def yes(v):
        return "-" if v is None else ("yes" if v else "no")

    head = ["series", "numerics", "N", "t (h)", "mass ratio", "realisations",
            *[h for _, h in MARKDOWN_MEASURES], "seed's regime", "in it (a_eq / periapsis; runs in it)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for p in points:
        t = "-" if p["t_end_h"] is None else f"{p['t_end_h']:g}"
        cells = [p["series"], p["numerics"], str(p["n_particles"]), t, f"{p['mass_ratio']:g}", str(p["realisations"]),
                 *[_cell(p, k) for k, _ in MARKDOWN_MEASURES], p["seed_regime"],
                 f"{yes(p['matches_seed'])} / {yes(p['matches_seed_periapsis'])} "
                 f"({p['realisations_matching']}, {p['realisations_matching_periapsis']} of {p['realisations']})"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def report(out, title: str = "", bulk_iron: float = 0.3, selection: dict | None = None, at: float | None = None,
           name: str = "mass_ratio", include=()):
    """DIR/<name>_study.csv, DIR/<name>_points.csv and DIR/<name>_study.png from the sweeps under DIR
    (measures at ``at`` hours, or the runs' ends) and the rows of the earlier study tables ``include``
    (:func:`included_rows`; a run under DIR replaces an included row of the same series, numerics,
    seed, ratio, N and time). Returns (runs csv, points csv, png, rows, points)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = study_table(out, bulk_iron, selection, at)
    have = {_run_key(r) for r in rows}
    for path in include:
        extra = [r for r in included_rows(path, bulk_iron, selection) if _run_key(r) not in have]
        have |= {_run_key(r) for r in extra}
        rows += extra
    rows.sort(key=_row_order)
    points = point_table(rows, bulk_iron)
    runs_csv = write_csv(rows, out / f"{name}_study.csv", RUN_COLUMNS)
    points_csv = write_csv(points, out / f"{name}_points.csv", point_columns())
    png = plot_study(rows, points, out / f"{name}_study.png", title, bulk_iron)
    (out / f"{name}_points.md").write_text(markdown_table(points))
    return runs_csv, points_csv, png, rows, points


def main(argv=None) -> int:
    from taichi_sph.params import ParameterError, parse_assignments

    ap = argparse.ArgumentParser(prog="mass_ratio_study.py", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--series", default=None,
                    help=f"orbit series, comma-separated b=VALUE / L_total=VALUE (default {','.join(SERIES)})")
    ap.add_argument("--numerics", default=None, help=f"numerics presets (default {','.join(NUMERICS)})")
    ap.add_argument("--seeds", default=None,
                    help=f"realisations: particle-placement seeds (default {','.join(map(str, SEEDS))})")
    ap.add_argument("--ratios", default=None, help="mass ratios, comma-separated (a subset: any number)")
    ap.add_argument("--count", type=int, default=None,
                    help=f"instead of --ratios: this many ratios in [{RATIO_RANGE[0]}, {RATIO_RANGE[1]}] "
                         f"(at least {MIN_COUNT}; default {DEFAULT_COUNT})")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="benz1986 parameter for all runs, e.g. n=3008 t_end=24h")
    ap.add_argument("--out", type=Path, default=Path("sweeps/mass_ratio"), help="study folder")
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address (default: a local cluster)")
    ap.add_argument("--workers", type=int, default=None, help="local Dask workers")
    ap.add_argument("--threads-per-run", type=int, default=None, metavar="N",
                    help="Taichi CPU threads per run (default: cores // workers); e.g. 1 when two studies share "
                         "two cores")
    ap.add_argument("--arch", choices=("cpu", "cuda", "auto"), default=None)
    ap.add_argument("--plot-only", action="store_true", help="only tabulate and plot the sweeps under DIR")
    ap.add_argument("--at", type=float, default=None, metavar="HOURS",
                    help="the measures at this simulated time (from each run's impact_history) instead of "
                         "at the runs' ends; outputs DIR/mass_ratio_at<HOURS>h_*")
    ap.add_argument("--include", type=Path, action="append", default=[], metavar="CSV",
                    help="also tabulate the runs of an earlier report's *_study.csv whose folders are gone "
                         "(repeatable; a run under DIR takes precedence)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    try:
        if args.at is not None and not args.at >= 0:
            raise ValueError(f"--at {args.at}: expected a time >= 0 (hours)")
        from taichi_sph.sweep import check_layout, plan_sweep

        check_layout(args.workers, args.threads_per_run)
        if args.ratios is not None and args.count is not None:
            raise ValueError("give --ratios or --count, not both")
        sel = {"series": parse_series(args.series) if args.series is not None else None,
               "numerics": parse_numerics(args.numerics) if args.numerics is not None else None,
               "seeds": parse_seeds(args.seeds) if args.seeds is not None else None,
               "ratios": (parse_ratios(args.ratios) if args.ratios is not None
                          else ratios(args.count) if args.count is not None else None)}
        sets = parse_assignments(args.sets)
        plan_args = (sel["series"] or list(SERIES), sel["numerics"] or list(NUMERICS), sel["seeds"] or list(SEEDS),
                     sel["ratios"] or ratios())
        first = study_sweeps(*plan_args, sets, args.out)[0]
        plan_sweep(SCENE, *first[1:], first[0])  # the --set keys and values, against the scene
    except (ValueError, ParameterError) as exc:
        print(f"mass_ratio_study: error: {exc}", file=sys.stderr)
        return 2
    bulk = float(sets.get("core_fraction", 0.3))
    rc = 0
    if not args.plot_only:
        try:
            results = run_study(*plan_args, sets, args.out, scheduler=args.scheduler, workers=args.workers,
                                threads_per_run=args.threads_per_run, arch=args.arch, progress=not args.quiet)
        except ParameterError as exc:
            print(f"mass_ratio_study: error: {exc}", file=sys.stderr)
            return 2
        rc = 0 if all(r.ok for r in results) and len(results) == len(study_sweeps(*plan_args, sets, args.out)) else 3
    if not find_sweeps(args.out) and not args.include:
        print(f"mass_ratio_study: error: no sweep.csv under {args.out}", file=sys.stderr)
        return 2
    settings = ", ".join(f"{k}={v}" for k, v in sets.items())
    title = (f"benz1986: outcome against mass ratio{' (' + settings + ')' if settings else ''}; seed regimes "
             "shaded; mean and min-max of the realisations")
    if args.at is not None:
        title += f"; at t = {args.at:g} h"
    name = "mass_ratio" if args.at is None else f"mass_ratio_at{args.at:g}h"
    try:
        runs_csv, points_csv, png, rows, points = report(args.out, title, bulk, sel, args.at, name, args.include)
    except ValueError as exc:
        print(f"mass_ratio_study: error: {exc}", file=sys.stderr)
        return 2
    n_done = sum(r["status"] == "completed" for r in rows)
    print(f"mass-ratio study: {n_done}/{len(rows)} runs completed, {len(points)} points: {runs_csv}, {points_csv}, "
          f"{png}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
