"""Speed figures of taichi-sph, measured on this machine, with the baselines run in the same process.

Parts, each in its own process (a process holds one Taichi runtime, so f32 and
f64 need two):

* ``gravity``: direct-sum gravity pairs/s per mode (mixed, f64) and run
  precision at N = 4k, 32k, 128k, against the previous kernel (up to 32k) and a
  numpy all-pairs sum in the same process, with the force error of each mode
  (tools/bench_gravity.py);
* ``hydro``: the ``sedov`` scene (hydro only) at two sizes: neighbour pairs/s
  of the first density pass (from the grid, listing the neighbours), a later one
  and the force pass (from that list), the mean number of density iterations per
  step, particle updates per second;
* ``impact``: the whole ``benz1986`` step (hydro + Tillotson + gravity; global time steps) against N;
* ``lists``: the neighbour lists' build in ``benz1986`` after 400 and 2,000 sub-steps (every particle
  listed): its wall, candidates and listed neighbours per particle, against a gather of each particle's
  own reach only on the same state;
* ``step``: one ``ic_file`` step on a given IC (``--ic``; the 31,740-particle
  benchmark is made by ``python ../shared/tools/make_impact_ic.py 30000 ic.hdf5``
  with WoMa from pip), broken into neighbour grid / neighbour list / density / EOS / forces /
  gravity / the rest (integrator kicks and drifts, time step, host syncs), beside
  SWIFT's recorded 0.44 s per all-active step on the same file and machine class;
* ``bins``: sub-steps of individual time steps on the same IC: each sub-step's wall, its active
  particles and those beside them, and the pair kicks' pass (the near pairs' impulses) over the
  force pass's neighbour lists against the grid walk it replaced, timed on the same state;
* ``outputs``: one output on the same IC (the diagnostics and the impact monitor) after a step that
  ends on it, against what the previous code added there: the potential's own O(N^2) pass (now the
  step's gravity pass sums it) and the clump search of the second (periapsis) classification;
* ``--race``: the whole run SWIFT timed, ``taichi-sph run ic_file --set ic=FILE --set
  t_end=4000s`` with global and with individual time steps (``--timesteps``), each in a fresh
  process: wall, steps, particle updates, updates/s, energy and angular-momentum drift, beside
  SWIFT's recorded figures for the same file (192 s wall, 661 steps, 10.16 M updates, 2 threads);
* ``--main-job``: the README's main job, ``taichi-sph run benz1986`` (24 h), the same way, each mode
  against global steps in the same command and against issue 14's 2 minutes of stepping.

Usage: ``python tools/bench.py [--parts gravity hydro impact lists step bins outputs] [--ic FILE] [--quick]``, or
``python tools/bench.py --race --ic FILE [--timesteps global individual]``, or
``python tools/bench.py --main-job [--timesteps global individual]``.
Timings are best-of-repeats after a warm-up (compilation excluded). The machines
are shared: run it twice and compare.
"""
import argparse
import json
import math
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SWIFT_STEP_S = 0.44  # SWIFT, 2 threads, all-active step on the 31,740-particle IC (make_impact_ic.py docstring)
SWIFT_RACE = {"wall_s": 192.0, "steps": 661, "particle_updates": 10.16e6, "energy": 1.2e-3}  # t = 0-4000 s, same IC


def _sync():
    import taichi as ti

    ti.sync()


def _best(fn, repeats=5):
    fn()
    _sync()
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        _sync()
        best = min(best, time.perf_counter() - t0)
    return best


def _warm(sim, steps=3):
    sim.integrator.start()
    for _ in range(steps):  # compile everything
        sim.integrator.step(math.inf)
    _sync()


def _density_iterations(sim, steps=3):
    """Density passes per rate evaluation over a few steps, weighted by the particles each pass
    visits (a later pass visits only the particles whose h has not converged)."""
    hyd, n = sim.system.hydro, sim.system.n
    visited = [0]
    original = hyd._density_iteration
    pending = {"count": n}

    def counted(n_, it, *rest):
        visited[0] += n if it == 0 else pending["count"]
        counts = original(n_, it, *rest)  # (unconverged, listed again, outgrown)
        pending["count"] = int(counts[0])
        return counts

    hyd._density_iteration = counted
    evals0 = sim.system.rate_evaluations
    for _ in range(steps):
        sim.integrator.step(math.inf)
    hyd._density_iteration = original
    return visited[0] / n / max(1, sim.system.rate_evaluations - evals0)


def _pass_rates(sim):
    hyd, n = sim.system.hydro, sim.system.n
    pairs = int(sim.system.p.get("n_ngb").sum())

    def density_pass(it):
        hyd._reset_done(n)
        hyd._density_iteration(n, it, hyd.grid_fallback)

    t_first, t_later = _best(lambda: density_pass(0)), _best(lambda: density_pass(1))
    t_force = _best(lambda: hyd.compute_forces(n))
    return {"pairs": pairs, "first_density_pairs_per_s": pairs / t_first, "later_density_pairs_per_s": pairs / t_later,
            "force_pairs_per_s": pairs / t_force,
            "density_and_force_pairs_per_s": 2 * pairs / (t_first + t_force)}  # issue 11's "together"


def part_hydro(sizes, steps):
    import taichi_sph as ts

    rows = []
    for n_side in sizes:
        sim = ts.Simulation.from_scene("sedov", n=n_side, progress=False)
        _warm(sim)
        t_step = _best(lambda: sim.integrator.step(math.inf), steps)
        row = {"N": sim.system.n, "t_step_s": t_step, **_pass_rates(sim),
               "density_iterations": _density_iterations(sim), "particle_updates_per_s": sim.system.n / t_step}
        rows.append(row)
    return rows


def part_impact(sizes, steps):
    import taichi_sph as ts

    rows = []
    for n in sizes:
        sim = ts.Simulation.from_scene("benz1986", n=n, timestep="global", progress=False)
        _warm(sim)
        t_step = _best(lambda: sim.integrator.step(math.inf), steps)
        rows.append({"N": n, "t_step_s": t_step, "particle_updates_per_s": n / t_step,
                     "density_iterations": _density_iterations(sim), "dt_s": sim.integrator.dt_next * 3600.0})
    return rows


def part_step(ic, steps):
    """One all-active leapfrog step (global time steps) on an IC file, broken into its parts (each timed
    with syncs)."""
    import taichi_sph as ts

    sim = ts.Simulation.from_scene("ic_file", ic=str(ic), timestep="global", progress=False)
    _warm(sim)
    system, hyd = sim.system, sim.system.hydro
    parts = {"neighbour_build": 0.0, "neighbour_list": 0.0, "density": 0.0, "eos": 0.0, "forces": 0.0, "gravity": 0.0}
    targets = {"neighbour_build": (hyd, "build_grid"), "neighbour_list": (hyd, "list_neighbours"),
               "density": (hyd, "_density_iteration"),
               "eos": (hyd, "compute_state"), "forces": (hyd, "compute_forces"),
               "gravity": (system.gravity, "accumulate")}
    originals = {}
    for key, (obj, name) in targets.items():
        fn = getattr(obj, name)
        originals[key] = fn

        def timed(*a, _fn=fn, _key=key, **kw):
            _sync()
            t0 = time.perf_counter()
            out = _fn(*a, **kw)
            _sync()
            parts[_key] += time.perf_counter() - t0
            return out

        setattr(obj, name, timed)
    best, best_parts = math.inf, None
    for _ in range(steps):
        for k in parts:
            parts[k] = 0.0
        t0 = time.perf_counter()
        sim.integrator.step(math.inf)
        _sync()
        wall = time.perf_counter() - t0
        if wall < best:
            best, best_parts = wall, dict(parts)
    for key, (obj, name) in targets.items():
        setattr(obj, name, originals[key])
    t_plain = _best(lambda: sim.integrator.step(math.inf), steps)  # without the syncs of the breakdown
    row = {"N": system.n, "t_step_s": t_plain, "swift_step_s": SWIFT_STEP_S, "vs_swift": t_plain / SWIFT_STEP_S,
           **{f"{k}_s": v for k, v in best_parts.items()},
           "other_s": best - sum(best_parts.values()), "density_iterations": _density_iterations(sim)}
    return [row]


def part_bins(ic, steps):
    """Sub-steps of ``timestep=individual`` on an IC file: wall, active and beside particles, and the pair
    kicks' pass from the neighbour lists against the grid walk (LeapfrogBins._pair_kicks both ways)."""
    import taichi_sph as ts

    sim = ts.Simulation.from_scene("ic_file", ic=str(ic), timestep="individual", progress=False)
    _warm(sim)
    integ, n, hyd = sim.integrator, sim.system.n, sim.system.hydro
    rows = []
    for _ in range(steps):
        t0 = time.perf_counter()
        integ.step(math.inf)
        _sync()
        wall = time.perf_counter() - t0
        tick = integ.tick
        t_grid = _best(lambda: integ._pair_kicks(n, tick, False, False), 3)
        t_list = _best(lambda: integ._pair_kicks(n, tick, True, hyd.grid_fallback), 3)
        rows.append({"N": n, "substep_s": wall, "active": int(sim.system.p.get("active").sum()),
                     "beside": int(integ._beside.to_numpy()[:n].sum()), "pair_kicks_list_s": t_list,
                     "pair_kicks_grid_s": t_grid, "list_vs_grid": t_grid / t_list})
    return rows


def part_lists(scene, substeps, repeats, **scene_kw):
    """The neighbour lists' build after each number of ``substeps`` steps of ``scene`` (its defaults; one
    run): the build of every particle's list, a symmetric gather of the grid (every j within the larger of
    the two supports), its candidates and listed neighbours per particle, against a gather of each
    particle's own reach only (without the symmetric pairs; its rows are cut by their slab along x, the
    symmetric gather's by the distance to each cell, so at equal h it may visit more), timed on the same
    state."""
    import taichi as ti
    import taichi_sph as ts

    sim = ts.Simulation.from_scene(scene, progress=False, **scene_kw)
    sim.integrator.start()
    hyd, n = sim.system.hydro, sim.system.n
    grid, pairs = hyd.grid, hyd.pairs
    scale = pairs.skin * pairs.scale
    counts = ti.Vector.field(2, ti.i32, n)

    @ti.func
    def count(i, j, dx, acc: ti.template()):
        reach = scale * ti.max(pairs.h[i], pairs.h[j])
        acc[0] += 1
        acc[1] += ti.select(dx.dot(dx) < reach * reach, 1, 0)

    @ti.kernel
    def gather(symmetric: ti.template()):
        for i in range(n):
            acc = ti.Vector([0, 0])
            grid.for_each_neighbour(i, pairs.x[i], scale * pairs.h[i], count, acc, symmetric)
            counts[i] = acc

    rows, done, t = [], 0, 0.0
    for target in sorted(substeps):
        for _ in range(target - done):
            t += sim.integrator.step(math.inf)
        done = target
        if sim.system.p.has("active"):
            sim.system.p.active.fill(1)  # every particle listed
        hyd.list_pairs(n)
        t_build = _best(lambda: pairs.build(grid, n, hyd.unsolved), repeats)
        t_sym = _best(lambda: gather(True), repeats)
        sym = counts.to_numpy()
        t_own = _best(lambda: gather(False), repeats)
        own = counts.to_numpy()
        rows.append({"scene": scene, "N": n, "substeps": target, "t": t, "list_build_s": t_build,
                     "symmetric_gather_s": t_sym, "own_reach_gather_s": t_own,
                     "candidates_per_particle": float(sym[:, 0].mean()),
                     "own_reach_candidates_per_particle": float(own[:, 0].mean()),
                     "listed_per_particle": float(sym[:, 1].mean()),
                     "candidates_per_listed": float(sym[:, 0].sum() / max(1, sym[:, 1].sum()))})
    return rows


def part_outputs(ic, steps):
    """One output after a step that ends on it (the diagnostics, whose potential that step's gravity pass
    summed, and the impact monitor) against the previous code's: plus the potential's own pass and the
    periapsis classification's clump search."""
    import taichi_sph as ts
    from taichi_sph.analysis.impact import classify

    sim = ts.Simulation.from_scene("ic_file", ic=str(ic), timestep="global", progress=False)
    _warm(sim)
    system, integ = sim.system, sim.integrator
    integ.step(0.5 * integ.dt_next)  # below the step limit: the step ends on its dt_max, as on an output
    t_diag = _best(sim.diagnostics, steps)
    system.p.require("a_scratch", like="a")
    t_pass = _best(lambda: system.gravity.accumulate(system.p.x, system.p.m, system.p.h, system.p.a_scratch,
                                                     system.p.pot, system.n), steps)
    particles = sim.particles()
    t_monitor = _best(lambda: sim.setup.monitors["impact"](particles, sim.t), steps)
    args = (particles["x"], particles["v"], particles["m"])
    kw = dict(G=sim.setup.units.G, criterion="periapsis", density=particles["rho"], potential=particles["pot"])
    t_clumps = (_best(lambda: classify(*args, **kw), steps)
                - _best(lambda: classify(*args, clumps=False, **kw), steps))
    now = t_diag + t_monitor
    before = now + t_pass + t_clumps
    return [{"N": system.n, "output_s": now, "diagnostics_s": t_diag, "monitor_s": t_monitor,
             "previous_output_s": before, "potential_pass_s": t_pass, "clump_search_s": t_clumps,
             "previous_vs_now": before / now}]


def _child(part, precision, sizes, steps, ic):
    from taichi_sph import backend

    backend.init("cpu", precision)
    if part == "gravity":
        sys.path.insert(0, str(ROOT / "tools"))
        from bench_gravity import bench_gravity

        return bench_gravity(n_list=sizes, repeats=2)
    if part == "lists":
        return part_lists("benz1986", sizes, steps)
    if part in ("step", "bins", "outputs"):
        return {"step": part_step, "bins": part_bins, "outputs": part_outputs}[part](ic, steps)
    return {"hydro": part_hydro, "impact": part_impact}[part](sizes, steps)


def _run_child(part, precision, sizes, steps, ic):
    cmd = [sys.executable, __file__, "--child", part, "--precision", precision, "--sizes", *map(str, sizes),
           "--steps", str(steps)] + (["--ic", str(ic)] if ic else [])
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f"bench part {part} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def cli_runs(scene, sets, timesteps):
    """``taichi-sph run SCENE --set K=V ...`` once per time-step mode, each in a fresh process and folder:
    the summary's wall (the run's own), steps, particle updates, drifts, and the process's wall."""
    import tempfile

    cli = Path(sys.executable).with_name("taichi-sph")
    rows = []
    for mode in timesteps:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "run"
            cmd = [str(cli), "run", scene, *[a for kv in [*sets, f"timestep={mode}"] for a in ("--set", kv)],
                   "--out", str(out), "--quiet"]
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
            wall = time.perf_counter() - t0
            if proc.returncode != 0:
                raise RuntimeError(f"{scene} ({mode}) failed:\n{proc.stderr[-2000:]}")
            s = json.loads((out / "summary.json").read_text())
        updates = s["counters"].get("particle_updates", s["steps"] * s["n_particles"])
        rows.append({"code": "taichi-sph", "timestep": mode, "wall_s": s["wall_time_s"], "steps": s["steps"],
                     "particle_updates": updates, "energy": s["conservation"]["energy"],
                     "angular_momentum": s["conservation"]["angular_momentum"],
                     "updates_per_s": updates / s["wall_time_s"], "process_wall_s": wall})
    return rows


def race(ic, timesteps, t_end="4000s"):
    """SWIFT's benchmark run, once per time-step mode (:func:`cli_runs`), beside SWIFT's recorded figures."""
    rows = cli_runs("ic_file", [f"ic={ic}", f"t_end={t_end}"], timesteps)
    for r in rows:
        r["vs_swift_wall"] = r["wall_s"] / SWIFT_RACE["wall_s"]
    return [{"code": "SWIFT (recorded)", "timestep": "bins", **SWIFT_RACE,
             "updates_per_s": SWIFT_RACE["particle_updates"] / SWIFT_RACE["wall_s"]}, *rows]


MAIN_JOB_TARGET_S = 120.0  # issue 14: the default benz1986 to 24 h in <= 2 minutes of stepping


def main_job(timesteps, sets=()):
    """The README's main job (benz1986, its defaults but ``sets``), once per time-step mode (:func:`cli_runs`):
    each against global steps' wall in the same command (when run) and against issue 14's 2 minutes."""
    rows = cli_runs("benz1986", list(sets), timesteps)
    glob = next((r["wall_s"] for r in rows if r["timestep"] == "global"), None)
    for r in rows:
        if glob:
            r["vs_global_wall"] = r["wall_s"] / glob
        r["vs_2_min"] = r["wall_s"] / MAIN_JOB_TARGET_S
    return rows


def _print_table(title, rows):
    print(f"\n{title}")
    keys = list(dict.fromkeys(k for r in rows for k in r))
    print(" | ".join(keys))
    for r in rows:
        print(" | ".join(f"{r[k]:.3g}" if isinstance(r.get(k), float) else str(r.get(k, "")) for k in keys))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", default=["gravity", "hydro", "impact", "step"],
                    choices=("gravity", "hydro", "impact", "lists", "step", "bins", "outputs"))
    ap.add_argument("--ic", type=Path, default=None, help="IC file of the 'step' part (e.g. the 31,740-particle one)")
    ap.add_argument("--quick", action="store_true", help="small sizes (a smoke test of the tool)")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--precision", default="f64", help=argparse.SUPPRESS)
    ap.add_argument("--sizes", nargs="+", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--steps", type=int, default=5, help="timed steps per size")
    ap.add_argument("--race", action="store_true", help="SWIFT's benchmark run (needs --ic), instead of the parts")
    ap.add_argument("--main-job", action="store_true", help="the README's main job (benz1986, 24 h), instead of the parts")
    ap.add_argument("--timesteps", nargs="+", default=["global", "individual"], choices=("global", "individual"))
    ap.add_argument("--t-end", default="4000s", help="the race's simulated span (SWIFT's: 4000s)")
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(_child(args.child, args.precision, args.sizes, args.steps, args.ic), default=float))
        return 0
    print(f"machine: {platform.processor() or platform.machine()}, {platform.system()}, python "
          f"{platform.python_version()}, CPU backend")
    if args.race:
        if not args.ic:
            ap.error("--race needs --ic FILE (make it with `python ../shared/tools/make_impact_ic.py 30000 ic.hdf5`)")
        _print_table(f"race: ic_file to {args.t_end}", race(args.ic.resolve(), args.timesteps, args.t_end))
        return 0
    if args.main_job:
        _print_table("main job: benz1986 to 24 h", main_job(args.timesteps))
        return 0
    sizes = {"hydro": [12, 20] if args.quick else [24, 40],
             "gravity": [1024, 2048] if args.quick else [4096, 32768, 131072],
             "impact": [600, 1500] if args.quick else [1500, 3008], "lists": [20] if args.quick else [400, 2000],
             "step": [0], "bins": [0], "outputs": [0]}
    for part in args.parts:
        if part in ("step", "bins", "outputs") and not args.ic:
            print(f"\n{part}: skipped (give --ic FILE; make the benchmark IC with "
                  "`python ../shared/tools/make_impact_ic.py 30000 ic.hdf5`, WoMa from pip)")
            continue
        for prec in (["f64", "f32"] if part == "gravity" else ["f64"]):
            rows = _run_child(part, prec, sizes[part], 2 if args.quick else args.steps, args.ic)
            _print_table(f"{part} ({prec}, cpu)", rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
