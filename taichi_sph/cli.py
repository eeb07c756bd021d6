"""The ``taichi-sph`` command line.

    taichi-sph scenes
    taichi-sph params SCENE
    taichi-sph run SCENE [--set key=value ...] [--out DIR] [--arch cpu|cuda|auto] [--precision f64|f32]
                         [--checkpoint-every STEPS] [--checkpoint-wall SECONDS] [--resume] [--render|--no-render]
    taichi-sph render DIR|SNAPSHOT.hdf5 [--color ...] [--view top|side|oblique] [--slice WIDTH] [--fps N] [--png OUT]
    taichi-sph plot DIR
    taichi-sph export DIR|SNAPSHOT.hdf5 [--to FOLDER]
    taichi-sph sweep ...            (see taichi_sph.sweep)

Bad input (unknown scene or parameter, out-of-range value, a --resume whose
parameters differ from the run's run.json) is reported on one line with the
allowed values, exit code 2, before any kernel compiles. A run that fails
(NaN, time-step collapse) exits 3 after writing failure.json; Ctrl-C writes a
checkpoint at the next step boundary and exits 130 (SIGTERM: 143).
"""
import argparse
import json
import math
import shlex
import sys
from pathlib import Path

try:  # these load Taichi (about a second): Ctrl-C meanwhile ends quietly, as it does later
    from .params import ParameterError, parse_assignments
    from .scene import available_scenes, load_scene
except KeyboardInterrupt:
    sys.stderr.write("taichi-sph: interrupted\n")
    raise SystemExit(130) from None

EXIT_BAD_INPUT = 2
EXIT_RUN_FAILED = 3
EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_TERMINATED = 143  # 128 + SIGTERM
#: As taichi_sph.render.COLOR_MODES / VIEWS (repeated so that the parser needs neither matplotlib nor VTK).
COLOR_MODES = ("material", "density", "pressure", "temperature", "origin")
VIEWS = ("top", "side", "oblique")
#: Default wall-clock interval of checkpoints in ``taichi-sph run`` (seconds).
DEFAULT_CHECKPOINT_WALL = 1800.0


def _positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be at least 1")
    return v


def _float_arg(text, ok, rule):
    try:
        v = float(text) if text not in ("", None) else 0.0
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not ok(v):
        raise argparse.ArgumentTypeError(f"{text!r}: {rule}")
    return v


def _positive_float(text):
    return _float_arg(text, lambda v: 0 < v < math.inf, "must be a positive number")


def _nonneg_float(text):
    return _float_arg(text, lambda v: 0 <= v < math.inf, "must be a finite number >= 0")


def _fraction(text):
    return _float_arg(text, lambda v: 0 <= v < 1, "allowed range is [0, 1)")


def _out_dir(text):
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty folder name would write into the current directory")
    return Path(text)


class _Parser(argparse.ArgumentParser):
    """Usage errors on one line with a pointer to --help (exit code 2)."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _command_name(argv) -> str | None:
    """The subcommand in ``argv`` (first argument not starting with '-')."""
    for a in argv:
        if not a.startswith("-"):
            return a
    return None


def _parser(with_sweep: bool = False) -> argparse.ArgumentParser:
    ap = _Parser(prog="taichi-sph", description="SPH for planetary giant impacts (Benz 1986) on Taichi.")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("scenes", help="list the scenes with one-line descriptions")
    run = sub.add_parser("run", help="run a scene",
                         description="Run a scene and write snapshots, summary.json, run.json, log.txt and "
                                     "checkpoints to the output folder.")
    add_run_arguments(run, with_scene=True)
    show = sub.add_parser("params", help="list a scene's parameters with defaults, units and ranges")
    show.add_argument("scene")

    rend = sub.add_parser("render", help="render a run's snapshots to frames and a movie, or one snapshot to PNG",
                          description="With a run directory: render every snapshot to DIR/frames/NNNN.png and "
                                      "encode DIR/movie.mp4 (one camera and colour range for all frames). With a "
                                      "snapshot file: render it to a PNG (default: next to it, .png).")
    rend.add_argument("target", type=Path, help="run directory or snapshot_NNNN.hdf5 file")
    rend.add_argument("--color", choices=COLOR_MODES, default="material", help="colouring (default material)")
    rend.add_argument("--view", choices=VIEWS, default="top", help="camera (default top: onto the x-y plane)")
    rend.add_argument("--slice", dest="slice_width", type=_positive_float, default=None, metavar="WIDTH",
                      help="keep only a slab this thick across the view plane (snapshot length units)")
    rend.add_argument("--fps", type=_positive_float, default=10.0, help="movie frames per second (default 10)")
    rend.add_argument("--png", type=Path, default=None, metavar="OUT", help="output PNG of a single snapshot")
    rend.add_argument("--size", default="1024x768", metavar="WxH", help="image size in pixels (default 1024x768)")

    plot = sub.add_parser("plot", help="plot a run: conservation, impact analysis, radial profiles",
                          description="Write DIR/plots/{conservation,impact,profiles}.png (those the run has "
                                      "data for).")
    plot.add_argument("run_dir", type=Path, help="run directory")

    exp = sub.add_parser("export", help="export snapshots to VTK PolyData (.vtp) for ParaView",
                         description="Write one .vtp per snapshot (every PartType0 dataset as a point array) "
                                     "and a snapshots.pvd time series to DIR/vtp (or --to).")
    exp.add_argument("target", type=Path, help="run directory or snapshot_NNNN.hdf5 file")
    exp.add_argument("--to", type=Path, default=None, metavar="FOLDER", help="output folder (default DIR/vtp)")

    sweep = sub.add_parser("sweep", help="run a scene over a grid of parameter values",
                           description="Parameter sweeps (taichi_sph.sweep).")
    if with_sweep:
        try:
            from . import sweep as sweep_module
        except ModuleNotFoundError as exc:
            if exc.name != __package__ + ".sweep":
                raise
            sweep.set_defaults(sweep_missing="taichi_sph.sweep is not available in this installation")
            sweep.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
        else:
            sweep_module.add_arguments(sweep)
            sweep.set_defaults(sweep_run=sweep_module.run)
    return ap


def add_run_arguments(ap: argparse.ArgumentParser, with_scene: bool) -> None:
    if with_scene:
        ap.add_argument("scene", help="scene name (see `taichi-sph scenes`) or path to a scene file")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="set a scene parameter; values may carry units, e.g. t_end=24h v_imp=9.3km/s")
    ap.add_argument("--out", type=_out_dir, default=None, help="output folder (default runs/SCENE)")
    ap.add_argument("--arch", choices=("cpu", "cuda", "auto"), default=None, help="Taichi backend (default cpu)")
    ap.add_argument("--precision", choices=("f64", "f32"), default=None, help="floating point (default f64)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument("--checkpoint-every", type=_positive_int, default=None, metavar="STEPS",
                    help="write a checkpoint every STEPS steps (OUT/checkpoints, the last two kept)")
    ap.add_argument("--checkpoint-wall", type=_nonneg_float, default=DEFAULT_CHECKPOINT_WALL, metavar="SECONDS",
                    help=f"write a checkpoint every SECONDS of wall-clock time (default {DEFAULT_CHECKPOINT_WALL:g}; "
                         "0: off)")
    ap.add_argument("--resume", action="store_true",
                    help="continue the run in OUT from its newest valid checkpoint (same scene and --set values)")
    ap.add_argument("--dt-floor", type=_fraction, default=None, metavar="FRACTION",
                    help="stop the run (time-step collapse) when a step falls below FRACTION of the first step "
                         "(default 1e-4; 0: off)")
    ap.add_argument("--overwrite", action="store_true",
                    help="start afresh in an OUT that holds an earlier run (its checkpoints are removed)")
    ap.add_argument("--log-every", type=_positive_int, default=100, metavar="STEPS",
                    help="a progress line in OUT/log.txt every STEPS steps (default 100) ...")
    ap.add_argument("--log-wall", type=_positive_float, default=10.0, metavar="SECONDS",
                    help="... or every SECONDS of wall-clock time, whichever comes first (default 10)")
    ap.add_argument("--render", action=argparse.BooleanOptionalAction, default=None,
                    help="render the last snapshot to OUT/final.png at the end (default: on for giant impacts, "
                         "i.e. scenes with an 'impact' monitor)")


def _bad_input(msg: str) -> int:
    print(f"taichi-sph: error: {msg}", file=sys.stderr)
    return EXIT_BAD_INPUT


def cmd_scenes() -> int:
    for name, path in available_scenes().items():
        try:
            desc = load_scene(path).description
        except Exception as exc:  # a broken scene file must not hide the others
            desc = f"(cannot load: {exc})"
        print(f"{name:14s} {desc}")
    return 0


def cmd_params(scene_name: str) -> int:
    try:
        scene = load_scene(scene_name)
    except ParameterError as exc:
        return _bad_input(str(exc))
    for p in scene.parameters:
        print(f"{p.name:16s} default={p.default!s:12s} allowed {p.allowed():28s} {p.doc}")
    return 0


def _check_resume(out: Path, scene, params, args) -> str | None:
    """Compare a --resume with the run's run.json; an error message, or None. Fills in arch/precision."""
    from .io.atomic import normalise

    path = out / "run.json"
    if not path.is_file():
        return None
    try:
        prev = json.loads(path.read_text())
    except ValueError as exc:
        return f"--resume: cannot read {path}: {exc}"
    original = prev.get("command")
    hint = f"; the run was started with: {shlex.join(original) if isinstance(original, list) else original}" \
        if original else ""
    if prev.get("scene") not in (None, scene.name):
        return f"--resume: {out} holds a run of scene {prev.get('scene')!r}, not {scene.name!r}{hint}"
    mine, theirs = normalise(params), prev.get("parameters", {})
    if mine != theirs:
        diff = ", ".join(f"{k}={mine.get(k)!r} (run.json: {theirs.get(k)!r})"
                         for k in sorted(set(mine) | set(theirs)) if mine.get(k) != theirs.get(k))
        return f"--resume: parameters differ from the run in {out}: {diff}; resume with the same --set values{hint}"
    if args.precision is None:
        args.precision = prev.get("precision")
    elif prev.get("precision") not in (None, args.precision):
        return f"--resume: --precision {args.precision} but the run in {out} is {prev.get('precision')}"
    if args.arch is None and prev.get("arch") in ("cpu", "cuda"):
        args.arch = prev["arch"]
    return None


def _resume_command(prog, args, out) -> str:
    cmd = list(prog)
    for item in args.sets:
        cmd += ["--set", item]
    cmd += ["--out", str(out)]
    for flag, value in (("--arch", args.arch), ("--precision", args.precision),
                        ("--checkpoint-every", args.checkpoint_every)):
        if value is not None:
            cmd += [flag, str(value)]
    if args.checkpoint_wall != DEFAULT_CHECKPOINT_WALL:
        cmd += ["--checkpoint-wall", f"{args.checkpoint_wall:g}"]
    return shlex.join(cmd + ["--resume"])


def run_scene(scene_ref, args, prog=None, command=None) -> int:
    """Shared by ``taichi-sph run`` and scene files run as scripts. ``command``: the command line for run.json."""
    prog = prog or ["taichi-sph", "run", str(scene_ref)]
    try:
        scene = load_scene(scene_ref)
        params = scene.resolve(parse_assignments(args.sets))
    except ParameterError as exc:
        return _bad_input(str(exc))
    out = args.out or Path("runs") / scene.name
    if args.resume:
        msg = _check_resume(out, scene, params, args)
        if msg:
            return _bad_input(msg)
    from .run.folder import RunDirError, refuse_earlier_run

    try:  # before the set-up, which may settle planets for minutes
        refuse_earlier_run(out, args.resume, args.overwrite)
    except RunDirError as exc:
        return _bad_input(str(exc))
    from . import backend
    from .run.simulation import ResumeError, RunDirLocked, RunInterrupted, Simulation
    from .errors import RunFailure

    try:
        backend.init(args.arch, args.precision)
    except backend.BackendUnavailable as exc:
        return _bad_input(str(exc))
    try:
        setup = scene.setup(params)
    except ValueError as exc:
        return _bad_input(str(exc))
    try:
        sim = Simulation(setup, name=scene.name, parameters=params, progress=not args.quiet)
    except ValueError as exc:  # unusable initial particles (check_particles)
        return _bad_input(str(exc))
    resume_cmd = _resume_command(prog, args, out)
    try:
        summary = sim.run(out=out, checkpoint_every=args.checkpoint_every,
                          checkpoint_wall=args.checkpoint_wall or None, resume=args.resume, overwrite=args.overwrite,
                          **({} if args.dt_floor is None else {"dt_floor": args.dt_floor}),
                          log_every=args.log_every, log_wall=args.log_wall,
                          command=list(command or sys.argv), resume_command=resume_cmd)
    except (ResumeError, RunDirError, RunDirLocked) as exc:
        return _bad_input(str(exc))
    except Exception as exc:  # RunFailure (NaN, dt collapse, h runaway) or any other error inside the run
        what = str(exc) if isinstance(exc, RunFailure) else f"{type(exc).__name__}: {exc}"
        kept = (f"last good snapshot kept: {out / sim.snapshots[-1]}" if sim.snapshots
                else "no snapshot was written")
        print(f"taichi-sph: run failed: {what}\n{kept}; details in {out / 'failure.json'}", file=sys.stderr)
        return EXIT_RUN_FAILED
    except RunInterrupted as exc:
        import signal

        print(f"taichi-sph: {exc}\nresume with: {resume_cmd}", file=sys.stderr)
        return EXIT_TERMINATED if exc.signum == signal.SIGTERM else EXIT_INTERRUPTED
    print_summary(summary, out)
    want = args.render if args.render is not None else any("impact" in k for k in setup.monitors)
    if want and sim.snapshots:
        try:
            from .render import render_snapshot

            png = render_snapshot(out / sim.snapshots[-1], out / "final.png")
            print(f"picture: {png}")
        except Exception as exc:  # rendering needs OpenGL (EGL/OSMesa); the run itself succeeded
            print(f"taichi-sph: warning: could not render {out / sim.snapshots[-1]}: {exc}", file=sys.stderr)
    return 0


def print_summary(summary: dict, out: Path) -> None:
    short = {k: summary[k] for k in ("scene", "status", "n_particles", "steps", "t_end", "wall_time_s")}
    print(json.dumps(short))
    if summary.get("conservation"):
        print("conservation (relative change):", ", ".join(f"{k} {v:.2e}" if v is not None else f"{k} n/a (periodic)"
                                                          for k, v in summary["conservation"].items()))
    for key in ("error", "impact"):
        if summary.get(key):
            print(f"{key}:", ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                     for k, v in summary[key].items()))
    print(f"outputs in {out}")


# ------------------------------------------------------------------ render, plot, export
def _parse_size(text: str):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
        if w < 16 or h < 16:
            raise ValueError
        return w, h
    except ValueError:
        raise ParameterError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 1024x768") from None


def _snapshots_of(target: Path):
    """(run directory, snapshot paths) of a run directory or one snapshot file; ParameterError if none."""
    from .io.snapshot import list_snapshots

    if target.is_dir():
        snaps = list_snapshots(target)
        if not snaps:
            raise ParameterError(f"{target}: no snapshot_NNNN.hdf5 files in this folder")
        return target, snaps
    if target.is_file():
        return target.parent, [target]
    raise ParameterError(f"{target}: no such run directory or snapshot file")


def cmd_render(args) -> int:
    try:
        size = _parse_size(args.size)
        run_dir, snaps = _snapshots_of(args.target)
        if args.png is not None and args.target.is_dir():
            raise ParameterError("--png is for a single snapshot; a run directory renders to DIR/frames and "
                                 "DIR/movie.mp4")
    except ParameterError as exc:
        return _bad_input(str(exc))
    from .render import render_run, render_snapshot

    if args.target.is_dir():
        import warnings

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            frames, movie = render_run(run_dir, color=args.color, view=args.view, slice_width=args.slice_width,
                                       fps=args.fps, window_size=size)
        for w in caught:
            print(f"taichi-sph render: warning: {w.message}", file=sys.stderr)
        print(f"{len(frames)} frames in {frames[0].parent}")
        print(f"movie: {movie}")
    else:
        png = args.png or args.target.with_suffix(".png")
        png = render_snapshot(args.target, png, color=args.color, view=args.view, slice_width=args.slice_width,
                              window_size=size)
        print(f"picture: {png}")
    return 0


def cmd_plot(args) -> int:
    if not args.run_dir.is_dir():
        return _bad_input(f"{args.run_dir}: no such run directory")
    from .render.plots import plot_run

    try:
        paths = plot_run(args.run_dir)
    except ValueError as exc:
        return _bad_input(str(exc))
    for p in paths:
        print(p)
    return 0


def _write_pvd(path: Path, entries) -> None:
    """A ParaView collection (time series) of .vtp files: ``entries`` = [(time, file name)]."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
    lines += [f'    <DataSet timestep="{t!r}" group="" part="0" file="{name}"/>' for t, name in entries]
    lines += ["  </Collection>", "</VTKFile>", ""]
    path.write_text("\n".join(lines))


def cmd_export(args) -> int:
    try:
        run_dir, snaps = _snapshots_of(args.target)
    except ParameterError as exc:
        return _bad_input(str(exc))
    import h5py
    import numpy as np

    from .render import export_vtp

    dest = args.to or run_dir / "vtp"
    dest.mkdir(parents=True, exist_ok=True)
    entries, skipped = [], 0
    for snap in snaps:
        try:
            vtp = export_vtp(snap, dest / (snap.stem + ".vtp"))
            with h5py.File(snap, "r") as f:
                t = float(np.ravel(f["Header"].attrs.get("Time", [0.0]))[0]) if "Header" in f else 0.0
        except (OSError, ValueError, KeyError) as exc:  # an unreadable snapshot: say which, export the rest
            print(f"taichi-sph export: skipped {snap}: {type(exc).__name__}: {exc}", file=sys.stderr)
            skipped += 1
            continue
        entries.append((t, vtp.name))
        print(vtp)
    if len(snaps) > 1 and entries:
        _write_pvd(dest / "snapshots.pvd", entries)
        print(dest / "snapshots.pvd")
    return 1 if skipped else 0


def cmd_sweep(args) -> int:
    if getattr(args, "sweep_missing", None):
        return _bad_input(args.sweep_missing)
    return int(args.sweep_run(args) or 0)


def main(argv=None) -> int:
    command = list(sys.argv) if argv is None else ["taichi-sph", *argv]
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser(with_sweep=_command_name(argv) == "sweep").parse_args(argv)
    try:
        if args.command == "scenes":
            return cmd_scenes()
        if args.command == "params":
            return cmd_params(args.scene)
        if args.command == "run":
            return run_scene(args.scene, args, command=command)
        if args.command in ("render", "plot", "export"):
            try:
                return {"render": cmd_render, "plot": cmd_plot, "export": cmd_export}[args.command](args)
            except (OSError, RuntimeError, ValueError, KeyError) as exc:  # unreadable snapshot, no OpenGL, ...
                target = getattr(args, "target", None) or getattr(args, "run_dir", None)
                where = f"{target}: " if target is not None and str(target) not in str(exc) else ""
                print(f"taichi-sph {args.command}: error: {where}{type(exc).__name__}: {exc}", file=sys.stderr)
                return 1
        if args.command == "sweep":
            return cmd_sweep(args)
    except KeyboardInterrupt:  # Ctrl-C outside a run's step loop (setup, rendering)
        print("taichi-sph: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_BAD_INPUT


def scene_main(path) -> None:
    """Entry point of a scene file run as a script: ``python scenes/sod.py --set n=800``."""
    ap = _Parser(prog=Path(path).name, description=load_scene(path).description)
    add_run_arguments(ap, with_scene=False)
    sys.exit(run_scene(path, ap.parse_args(), prog=["python", str(path)]))


if __name__ == "__main__":
    sys.exit(main())
