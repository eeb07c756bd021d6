"""``taichi-sph render | plot | export`` on a tiny Sedov run directory, and ``run --render``.

The commands run in process through ``cli.main`` (the console script is the
same function; ``test_cli.py`` covers the subprocess path), with small images
to keep VTK fast.
"""
import json

import numpy as np
import pytest
import pyvista as pv

from taichi_sph import cli, render

SIZE = ["--size", "320x240"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A 3-snapshot Sedov run made by ``taichi-sph run ... --render`` (the picture is asked for explicitly)."""
    out = tmp_path_factory.mktemp("cli_render") / "sedov"
    rc = cli.main(["run", "sedov", "--set", "n=12", "--set", "t_end=0.004", "--set", "n_snapshots=2",
                   "--out", str(out), "--quiet", "--render"])
    assert rc == 0
    return out


def test_run_writes_run_json_log_and_final_picture(run_dir):
    run = json.loads((run_dir / "run.json").read_text())
    assert run["scene"] == "sedov" and run["parameters"]["n"] == 12 and run["precision"] in ("f64", "f32")
    assert {"taichi", "numpy", "h5py", "python"} <= set(run["versions"]) and run["git_revision"]
    assert run["arch"] in ("cpu", "cuda") and run["device"]["arch"] == run["arch"] and run["start_time"]
    assert "--render" in run["command"]
    log = (run_dir / "log.txt").read_text()
    assert "start sedov" in log and "snapshot snapshot_0002.hdf5" in log and "completed" in log
    assert (run_dir / "final.png").stat().st_size > 0


def test_render_dir_writes_frames_and_movie(run_dir, capsys):
    assert cli.main(["render", str(run_dir), "--color", "density", "--view", "oblique", "--fps", "4", *SIZE]) == 0
    frames = sorted((run_dir / "frames").glob("*.png"))
    assert [f.name for f in frames] == ["0000.png", "0001.png", "0002.png"]  # one per snapshot
    movie = run_dir / "movie.mp4"
    assert movie.stat().st_size > 0 and "movie.mp4" in capsys.readouterr().out
    import imageio_ffmpeg

    n_frames, _ = imageio_ffmpeg.count_frames_and_secs(str(movie))
    assert n_frames == 3


def test_render_one_snapshot(run_dir, tmp_path):
    png = tmp_path / "one.png"
    rc = cli.main(["render", str(run_dir / "snapshot_0002.hdf5"), "--png", str(png), "--color", "pressure",
                   "--slice", "0.2", "--view", "side", *SIZE])
    assert rc == 0
    from matplotlib.image import imread

    img = imread(str(png))
    assert img.shape[:2] == (240, 320) and np.ptp(img[..., :3]) > 0


def test_plot_dir(run_dir, capsys):
    assert cli.main(["plot", str(run_dir)]) == 0
    written = {p.name for p in (run_dir / "plots").glob("*.png")}
    assert {"conservation.png", "profiles.png"} <= written
    assert "conservation.png" in capsys.readouterr().out


def test_export_dir_writes_vtp_per_snapshot(run_dir):
    assert cli.main(["export", str(run_dir)]) == 0
    vtps = sorted((run_dir / "vtp").glob("*.vtp"))
    assert [p.name for p in vtps] == ["snapshot_0000.vtp", "snapshot_0001.vtp", "snapshot_0002.vtp"]
    cloud = pv.read(str(vtps[-1]))
    assert cloud.n_points == 12**3 and "Densities" in cloud.point_data
    assert (run_dir / "vtp" / "snapshots.pvd").read_text().count("<DataSet") == 3


@pytest.mark.parametrize("command", ["render", "plot", "export"])
def test_missing_target_exits_2(command, tmp_path, capsys):
    assert cli.main([command, str(tmp_path / "nowhere")]) == cli.EXIT_BAD_INPUT
    assert "nowhere" in capsys.readouterr().err


def test_resume_with_other_parameters_exits_2(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "run.json").write_text(json.dumps({"scene": "sedov", "parameters": {"n": 16}, "command": ["x"]}))
    assert cli.main(["run", "sedov", "--set", "n=12", "--out", str(out), "--resume"]) == cli.EXIT_BAD_INPUT
    assert "n=12" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["render", "plot", "export", "run"])
def test_help(command, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main([command, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "usage" in out.lower()
    if command == "render":
        assert all(flag in out for flag in ("--color", "--view", "--slice", "--fps", "--png"))
    if command == "run":
        assert all(flag in out for flag in ("--checkpoint-every", "--checkpoint-wall", "--resume", "--render"))


def test_cli_choices_match_renderer():
    assert set(cli.COLOR_MODES) == set(render.COLOR_MODES) and set(cli.VIEWS) == set(render.VIEWS)
