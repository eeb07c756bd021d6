"""The output folder of a run: what marks an earlier run there, and the policy that protects it.

A fresh run never writes into a folder that holds an earlier run's outputs unless asked to
(``--overwrite``) or continuing it (``--resume``); the folder must be writable before anything starts.
"""
from pathlib import Path


class RunDirError(ValueError):
    """The output folder cannot take this run: not a folder, or an earlier run's outputs are there
    (neither resume nor overwrite was asked for)."""


#: Files and folders that mark an earlier run in an output folder.
RUN_MARKERS = ("run.json", "summary.json", "log.txt", "failure.json", "checkpoints")


def check_out_folder(out: Path, resume: bool, overwrite: bool) -> None:
    """Raise :class:`RunDirError` unless ``out`` can take this run; create it."""
    refuse_earlier_run(out, resume, overwrite)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".taichi-sph-write-test"
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise RunDirError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None


def refuse_earlier_run(out: Path, resume: bool, overwrite: bool) -> None:
    """Raise :class:`RunDirError` if ``out`` is not a folder or holds an earlier run that this one
    would write over (neither ``resume`` nor ``overwrite``); creates nothing, so the command line
    asks it before a scene is set up."""
    if out.exists() and not out.is_dir():
        raise RunDirError(f"--out {out}: exists and is not a folder")
    if not resume and not overwrite and out.is_dir():
        earlier = sorted(p.name for p in out.iterdir() if p.name in RUN_MARKERS or p.name.startswith("snapshot_"))
        if earlier:
            raise RunDirError(f"--out {out}: holds an earlier run ({', '.join(earlier[:4])}"
                              f"{', ...' if len(earlier) > 4 else ''}); continue it with --resume, "
                              "replace it with --overwrite, or choose another folder")


def clear_earlier_run(out: Path, n_snapshots: int) -> list[str]:
    """Before a fresh start in ``out`` (its policy already checked): remove an earlier run's
    checkpoints and its snapshots beyond this run's ``n_snapshots`` (the others are overwritten as
    this run writes them). Returns what was done, for the log."""
    from ..io.checkpoint import list_checkpoints
    from ..io.snapshot import list_snapshots

    done = []
    old = list_checkpoints(out)
    for path in old:
        path.unlink(missing_ok=True)
    if old:
        done.append(f"removed {len(old)} checkpoint(s) of an earlier run")
    for path in list_snapshots(out):
        if int(path.stem.split("_")[1]) > n_snapshots:
            path.unlink(missing_ok=True)
    return done
