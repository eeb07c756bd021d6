"""Bad input and faults, as a new user meets them: every case exits with the documented code and a
one-line message naming the culprit, prints no traceback, and loses nothing.

Exit codes: 2 bad input (before any kernel compiles), 3 a run that failed (summary.json status
"failed", failure.json written). The cases are the ones found by trying ~100 bad inputs by hand,
plus fuzzed values for every parameter of two scenes.
"""
import json
import random

import h5py
import numpy as np
import pytest

from taichi_sph.io.snapshot import write_snapshot
from taichi_sph.units import PLANETARY
from test_cli import error_line, taichi_sph

SOD = ("run", "sod", "--set", "n=20", "--set", "t_end=0.002", "--quiet")
SOD_LONGER = ("run", "sod", "--set", "n=20", "--set", "t_end=0.01", "--quiet")


def _no_traceback(proc):
    assert "Traceback" not in proc.stderr + proc.stdout, proc.stderr


def _bad(proc, *words):
    """Exit 2, one line on stderr naming every word, no traceback."""
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    _no_traceback(proc)
    line = error_line(proc)
    for w in words:
        assert w in line, line
    return line


def _ic(path, n=40, **override):
    """A small valid planetary IC in SWIFT's layout (granite ball), with datasets overridden."""
    x = np.random.default_rng(1).uniform(-0.5, 0.5, (n, 3))
    write_snapshot(path, {"Coordinates": x, "Velocities": np.zeros((n, 3)), "Masses": np.full(n, 1e-3),
                          "SmoothingLengths": np.full(n, 0.1), "InternalEnergies": np.full(n, 1e-3),
                          "ParticleIDs": np.arange(n), "MaterialIDs": np.full(n, 101),
                          "Densities": np.full(n, 3.0), "Pressures": np.zeros(n)},
                   time=0.0, units=PLANETARY, dim=3, box_size=None, parameters={}, run_name="test")
    if override:
        with h5py.File(path, "r+") as f:
            g = f["PartType0"]
            for name, value in override.items():
                attrs = dict(g[name].attrs) if name in g else {}
                if name in g:
                    del g[name]
                if value is not None:
                    d = g.create_dataset(name, data=value)
                    for k, v in attrs.items():
                        d.attrs[k] = v
    return path


# ------------------------------------------------------------ a crash is a failure
def test_any_crash_in_a_run_is_recorded_as_failed(tmp_path):
    """An OSError inside the run loop (a folder where snapshot 2 must go) is a failed run: exit 3,
    summary.json status failed, failure.json with the exception, one message, no traceback."""
    out = tmp_path / "X"
    (out / "snapshot_0002.hdf5").mkdir(parents=True)
    proc, _ = taichi_sph(*SOD, "--set", "n_snapshots=4", "--out", str(out), "--overwrite")
    assert proc.returncode == 3, proc.stderr
    _no_traceback(proc)
    assert "run failed" in proc.stderr and "IsADirectoryError" in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    failure = json.loads((out / "failure.json").read_text())
    assert failure["error"] == "IsADirectoryError" and failure["traceback"]
    assert "completed" not in (out / "log.txt").read_text().split("FAILED")[-1]


def test_sweep_reruns_a_failed_point():
    from taichi_sph.sweep import is_finished, run_command

    task = {"scene": "sod", "rundir": "r", "sets": {"n": 20}}
    assert "--overwrite" in run_command(task, resume=False) and "--resume" in run_command(task, resume=True)
    assert not is_finished("/nonexistent")


# ------------------------------------------------------------ initial conditions
@pytest.mark.parametrize("case", ["missing", "text", "lengths", "two_columns", "nan_x", "h_zero", "u_negative",
                                  "m_negative", "mat_float"])
def test_bad_ic_file_is_one_line_exit_2(case, tmp_path):
    ic = tmp_path / "ic.hdf5"
    words = {"missing": ["no such file"], "text": ["not a readable HDF5 file"],
             "lengths": ["PartType0/Masses", "one row per particle"],
             "two_columns": ["PartType0/Coordinates", "shape"],
             "nan_x": ["PartType0/Coordinates", "particle 5", "finite"],
             "h_zero": ["PartType0/SmoothingLengths", "particle 7", "> 0"],
             "u_negative": ["PartType0/InternalEnergies", "particle 3", ">= 0"],
             "m_negative": ["PartType0/Masses", "particle 0", "> 0"],
             "mat_float": ["PartType0/MaterialIDs", "integers"]}[case]
    if case == "text":
        ic.write_text("not hdf5\n")
    elif case != "missing":
        n = 40
        x = np.random.default_rng(1).uniform(-0.5, 0.5, (n, 3))
        over = {
            "lengths": {"Masses": np.full(n + 3, 1e-3)},
            "two_columns": {"Coordinates": x[:, :2]},
            "nan_x": {"Coordinates": np.where(np.arange(n)[:, None] == 5, np.nan, x)},
            "h_zero": {"SmoothingLengths": np.where(np.arange(n) == 7, 0.0, 0.1)},
            "u_negative": {"InternalEnergies": np.where(np.arange(n) == 3, -1.0, 1e-3)},
            "m_negative": {"Masses": np.full(n, -1e-3)},
            "mat_float": {"MaterialIDs": np.full(n, 101.5)},
        }[case]
        _ic(ic, n, **over)
    proc, _ = taichi_sph("run", "ic_file", "--set", f"ic={ic}", "--out", str(tmp_path / "o"), "--quiet")
    _bad(proc, *words)
    assert not (tmp_path / "o" / "summary.json").exists()


@pytest.mark.parametrize("key", ["target_ic", "impactor_ic"])
def test_missing_body_ic(key, tmp_path):
    """Refused when the parameters are resolved (the impactor's used to wait until the target was settled)."""
    proc, _ = taichi_sph("run", "benz1986", "--set", f"{key}={tmp_path / 'none.hdf5'}", "--out",
                         str(tmp_path / "o"), "--quiet")
    _bad(proc, key, "none.hdf5", "no such file")


def test_f32_ic_is_converted_in_f64(tmp_path):
    """An IC stored in float32 in SI units: masses are converted in float64 (no 3e-8 rounding)."""
    from taichi_sph.io.snapshot import read_snapshot
    from taichi_sph.units import M_EARTH

    ic = tmp_path / "ic.hdf5"
    m32 = np.full(10, 0.1 * M_EARTH / 10, dtype=np.float32)
    with h5py.File(ic, "w") as f:
        u = f.create_group("Units")
        for k, v in (("Unit mass in cgs (U_M)", 1e3), ("Unit length in cgs (U_L)", 1e2), ("Unit time in cgs (U_t)", 1.0),
                     ("Unit current in cgs (U_I)", 1.0), ("Unit temperature in cgs (U_T)", 1.0)):
            u.attrs[k] = v
        g = f.create_group("PartType0")
        g["Coordinates"] = np.zeros((10, 3), np.float32)
        g["Masses"] = m32
    snap = read_snapshot(ic, units=PLANETARY)
    assert snap.particles["Masses"].dtype == np.float64
    np.testing.assert_allclose(snap.particles["Masses"], float(m32[0]) / PLANETARY.mass_kg, rtol=1e-15)


# ------------------------------------------------------------ the output folder
def test_fresh_run_into_an_earlier_run_is_refused(tmp_path):
    out = tmp_path / "run"
    proc, _ = taichi_sph(*SOD, "--out", str(out), "--checkpoint-every", "1")
    assert proc.returncode == 0, proc.stderr
    before = sorted(p.name for p in out.rglob("*"))
    proc, _ = taichi_sph(*SOD, "--out", str(out))
    _bad(proc, str(out), "--resume", "--overwrite")
    assert sorted(p.name for p in out.rglob("*")) == before  # nothing lost
    proc, _ = taichi_sph(*SOD, "--out", str(out), "--overwrite")
    assert proc.returncode == 0, proc.stderr


def test_earlier_run_is_refused_before_the_set_up(tmp_path, monkeypatch, capsys):
    """A folder holding an earlier run is refused before the backend starts or the scene is set up
    (an impact scene would settle both planets first), and nothing in it changes."""
    from taichi_sph import backend, cli

    out = tmp_path / "earlier"
    out.mkdir()
    (out / "summary.json").write_text("{}")

    def no_backend(*args, **kwargs):
        raise AssertionError("the backend started before the output folder was checked")

    monkeypatch.setattr(backend, "init", no_backend)
    rc = cli.main(["run", "benz1986", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == cli.EXIT_BAD_INPUT and "holds an earlier run" in err and len(err.strip().splitlines()) == 1
    assert [p.name for p in out.iterdir()] == ["summary.json"]


@pytest.mark.parametrize("scene", ["benz1986", "planet", "ic_file"])
def test_missing_eos_tables_folder_is_refused_at_once(scene, tmp_path, monkeypatch, capsys):
    """A mistyped eos_tables folder is refused before anything is built, even where no material needs
    a table (Tillotson only)."""
    from taichi_sph import backend, cli

    def no_backend(*args, **kwargs):
        raise AssertionError("the backend started before the parameters were checked")

    monkeypatch.setattr(backend, "init", no_backend)
    extra = ["--set", f"ic={tmp_path / 'ic.hdf5'}"] if scene == "ic_file" else []
    rc = cli.main(["run", scene, "--set", f"eos_tables={tmp_path / 'nowhere'}", *extra, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == cli.EXIT_BAD_INPUT and "eos_tables" in err and "no such folder" in err, err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


@pytest.mark.parametrize("where", ["file", "proc", "empty", "readonly"])
def test_unusable_out_is_one_line_exit_2(where, tmp_path):
    import os

    if where == "file":
        target = tmp_path / "f"
        target.write_text("mine")
    elif where == "proc":
        target = "/proc/x"
    elif where == "empty":
        target = ""
    else:
        if os.geteuid() == 0:
            target = "/proc/sys/x"  # root may write anywhere on a normal file system
        else:
            ro = tmp_path / "ro"
            ro.mkdir()
            ro.chmod(0o500)
            target = ro / "x"
    proc, _ = taichi_sph(*SOD, "--out", str(target), cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    _no_traceback(proc)
    assert len([ln for ln in proc.stderr.splitlines() if ln.strip()]) == 1, proc.stderr
    if where == "file":
        assert (tmp_path / "f").read_text() == "mine"
    assert not list(tmp_path.glob("snapshot_*"))


def test_resume_with_only_corrupt_checkpoints_is_refused(tmp_path):
    out = tmp_path / "run"
    proc, _ = taichi_sph(*SOD_LONGER, "--out", str(out), "--checkpoint-every", "2")
    assert proc.returncode == 0, proc.stderr
    ckpts = sorted((out / "checkpoints").glob("*.h5"))
    assert ckpts
    for c in ckpts:
        c.write_bytes(b"garbage")
    proc, _ = taichi_sph(*SOD_LONGER, "--out", str(out), "--resume")
    line = _bad(proc, "no valid checkpoint")
    assert all(c.name in line for c in ckpts)
    assert all(c.exists() for c in ckpts)


# ------------------------------------------------------------ command line
@pytest.mark.parametrize("args,words", [
    (("--set", "n=20", "--set", "n=30"), ["n", "twice"]),
    (("--checkpoint-wall", "nan"), ["--checkpoint-wall"]),
    (("--checkpoint-wall", "inf"), ["--checkpoint-wall"]),
    (("--checkpoint-every", "0"), ["--checkpoint-every"]),
    (("--dt-floor", "2"), ["--dt-floor"]),
    (("--bogus",), ["--bogus"]),
])
def test_command_line_errors_are_one_line(args, words, tmp_path):
    proc, _ = taichi_sph("run", "sod", *args, "--out", str(tmp_path / "o"))
    line = _bad(proc, *words)
    assert "--help" in line or "twice" in line


def test_arch_cuda_without_a_gpu_is_refused(tmp_path):
    import shutil

    if shutil.which("nvidia-smi"):
        pytest.skip("this machine has an NVIDIA driver: --arch cuda may work here")
    proc, _ = taichi_sph(*SOD, "--arch", "cuda", "--out", str(tmp_path / "o"))
    _bad(proc, "--arch cuda", "--arch auto")


# ------------------------------------------------------------ time-step collapse
def test_time_step_collapse_stops_the_run(tmp_path):
    """A step below --dt-floor times the first step stops with exit 3, naming the limiting particle.
    (A Sedov blast's step grows from its first; with a floor of 0.9 the first shrinking step fails.)"""
    out = tmp_path / "run"
    proc, _ = taichi_sph("run", "evrard", "--set", "n=10", "--set", "t_end=0.8", "--quiet", "--dt-floor", "0.9",
                         "--out", str(out))
    assert proc.returncode == 3, proc.stderr
    _no_traceback(proc)
    assert "fell below the floor" in proc.stderr and "particle" in proc.stderr
    failure = json.loads((out / "failure.json").read_text())
    assert isinstance(failure["particle"], int) and failure["info"]["criterion"] in ("courant", "acceleration")


# ------------------------------------------------------------ fuzzed parameters
_FUZZ = ["", "abc", "nan", "inf", "-inf", "-1", "1e400", "3kg/s", "None", "0x10", "[1,2]", "1e-400"]


def _scene_names():
    from taichi_sph.scene import available_scenes

    return sorted(available_scenes())


@pytest.mark.parametrize("scene", _scene_names())
def test_fuzzed_parameter_values(scene, tmp_path):
    """Random bad values for every parameter: exit 2 and a line naming the parameter, or a valid run
    set-up (the value was in fact allowed). Checked without running: `params` lists them, and each
    value goes through the same parser as `run` (taichi_sph.params)."""
    from taichi_sph.params import ParameterError
    from taichi_sph.scene import load_scene

    sc = load_scene(scene)
    base = {"ic": str(tmp_path / "ic.hdf5")} if scene == "ic_file" else {}  # its one required parameter
    rng = random.Random(0)
    for p in sc.parameters:
        for value in rng.sample(_FUZZ, 6):
            try:
                sc.resolve({**base, p.name: value})
            except ParameterError as exc:
                msg = str(exc)
                assert p.name in msg and "\n" not in msg, msg
    # and one of them through the real command line
    if scene in ("sod", "benz1986"):
        bad = next(p.name for p in sc.parameters if p.kind in (int, float))
        proc, _ = taichi_sph("run", scene, "--set", f"{bad}=nan", "--out", str(tmp_path / "o"))
        _bad(proc, bad)


# ------------------------------------------------------------ render / plot / export
def test_export_skips_a_corrupt_snapshot_and_names_it(tmp_path):
    out = tmp_path / "run"
    proc, _ = taichi_sph(*SOD, "--set", "n_snapshots=3", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    (out / "snapshot_0002.hdf5").write_bytes(b"broken")
    proc, _ = taichi_sph("export", str(out))
    assert proc.returncode == 1
    _no_traceback(proc)
    assert "snapshot_0002.hdf5" in proc.stderr and "skipped" in proc.stderr
    vtp = sorted(p.name for p in (out / "vtp").iterdir())
    assert "snapshots.pvd" in vtp and "snapshot_0002.vtp" not in vtp and "snapshot_0003.vtp" in vtp


def test_plot_and_render_name_a_corrupt_snapshot(tmp_path):
    bad = tmp_path / "snapshot_0000.hdf5"
    bad.write_bytes(b"broken")
    proc, _ = taichi_sph("render", str(bad))
    assert proc.returncode != 0
    _no_traceback(proc)
    assert "snapshot_0000.hdf5" in proc.stderr


def test_ic_material_ids_follow_swift(tmp_path):
    """A SWIFT/WoMa IC's Til_ice (104) runs as ice, ANEOS forsterite (400) as its table; an HM80
    ice (201) IC, a family not implemented, is refused by name."""
    from taichi_sph.eos.materials import material
    from taichi_sph.eos.tabulated import woma_data_dir
    from taichi_sph.scene import load_scene

    scene = load_scene("ic_file")
    ice = _ic(tmp_path / "ice.hdf5", MaterialIDs=np.full(40, 104))
    setup = scene.setup(scene.resolve({"ic": str(ice)}))
    assert [material(i).name for i in setup.physics.eos.material_ids] == ["ice"]
    aneos = _ic(tmp_path / "aneos.hdf5", MaterialIDs=np.full(40, 400))
    if woma_data_dir() is not None:
        setup = scene.setup(scene.resolve({"ic": str(aneos)}))
        assert setup.physics.eos.name == "tabulated" and setup.physics.eos.material_ids == (400,)
    hm80 = _ic(tmp_path / "hm80.hdf5", MaterialIDs=np.full(40, 201))
    proc, _ = taichi_sph("run", "ic_file", "--set", f"ic={hm80}", "--out", str(tmp_path / "o"), "--quiet")
    _bad(proc, "HM80 ice (201)")


def test_ctrl_c_while_taichi_loads_is_quiet():
    """SIGINT 0.3 s after start lands while the CLI imports Taichi (about a second): exit 130,
    one line, no traceback. A signal that lands while Taichi's native library installs its own
    handlers is lost (the command then completes: rc 0, measured about one start in six), so a
    start whose signal was lost is tried again, up to five starts; none may print a traceback.
    The child gets SIGINT's default disposition, as a terminal's process does: a suite started in
    the background of a non-interactive shell inherits SIGINT ignored, and Python then installs no
    handler (every start lost: seen twice in this repository's background test runs)."""
    import signal
    import subprocess
    import time

    from test_cli import CLI

    def default_sigint():
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    for _ in range(5):
        proc = subprocess.Popen([*CLI, "scenes"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                preexec_fn=default_sigint)
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        assert "Traceback" not in err, err
        if proc.returncode != 0:
            break
    assert proc.returncode == 130, (proc.returncode, err)
    assert "interrupted" in err


def test_a_nan_that_spread_names_its_root_cause():
    """An inf injected into one particle's u spreads to its neighbours' accelerations within the
    step; the failure names that particle (its EOS state went bad first), not the lowest index."""
    import taichi_sph as ts
    from taichi_sph.errors import RunFailure

    sim = ts.Simulation.from_scene("sod", n=100, t_end=0.01, progress=False)
    system = sim.system
    sim.integrator.start()
    k = 60
    u = system.p.get("u")
    u[k] = np.inf
    system.p.load({"u": u})
    sim.integrator.step(1e-4)
    a = system.p.get("a")
    bad = np.nonzero(~np.isfinite(a).all(axis=1))[0]
    assert len(bad) > 1 and bad.min() < k  # the NaN spread to neighbours, some below k
    with pytest.raises(RunFailure, match=f"particle {k} .*first bad in its EOS state"):
        system.check_finite()
