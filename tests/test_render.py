"""Rendering: off-screen PyVista images and movie, ParaView export, matplotlib run plots (synthetic run)."""
import json

import imageio_ffmpeg
import numpy as np
import pytest
import pyvista as pv
from matplotlib.image import imread

from taichi_sph import render
from taichi_sph.io import list_snapshots, snapshot_path, write_snapshot
from taichi_sph.units import PLANETARY

N_BODY = 2000
TIMES = (0.0, 0.5, 1.0)  # hours


def _ball(rng, n, radius):
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return d * radius * rng.uniform(0.0, 1.0, n)[:, None] ** (1.0 / 3.0)


def _body(rng, n, radius, core_fraction, origin, centre, velocity, mass):
    x = _ball(rng, n, radius)
    r = np.linalg.norm(x, axis=1)
    core = r < core_fraction * radius
    rho_si = np.where(core, 11000.0, 3500.0) * (1.2 - 0.4 * r / radius)
    return {
        "x": x + centre,
        "v": np.tile(velocity, (n, 1)),
        "m": np.full(n, mass / n),
        "rho": rho_si / PLANETARY.density,
        "P": 3e11 * (1.0 - (r / radius) ** 2) / PLANETARY.pressure,
        "T": 2000.0 + 4000.0 * (1.0 - r / radius),
        "mat": np.where(core, 100, 101),
        "origin": np.full(n, origin),
    }


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """Three PLANETARY snapshots of a two-material target and impactor approaching it, and a summary.json."""
    out = tmp_path_factory.mktemp("render_run")
    rng = np.random.default_rng(1)
    target = _body(rng, N_BODY, 1.0, 0.55, 0, np.zeros(3), np.zeros(3), 0.89)
    impactor = _body(rng, N_BODY, 0.55, 0.5, 1, np.array([3.0, 0.9, 0.0]), np.array([-2.4, 0.0, 0.0]), 0.11)
    both = {k: np.concatenate([target[k], impactor[k]]) for k in target}
    n = len(both["m"])
    diagnostics = []
    for k, t in enumerate(TIMES):
        x = both["x"] + t * both["v"]
        particles = {
            "Coordinates": x,
            "Velocities": both["v"],
            "Masses": both["m"],
            "SmoothingLengths": 1.3 * (both["m"] / both["rho"]) ** (1 / 3),
            "InternalEnergies": np.full(n, 0.1),
            "ParticleIDs": np.arange(n),
            "Densities": both["rho"],
            "Pressures": both["P"],
            "MaterialIDs": both["mat"].astype(np.int32),
            "Temperatures": both["T"],
            "Origins": both["origin"].astype(np.int32),
            "Potentials": -np.ones(n),
        }
        write_snapshot(snapshot_path(out, k), particles, time=t, units=PLANETARY, dim=3, box_size=None,
                       parameters={}, run_name="render_test")
        p = (both["m"][:, None] * both["v"]).sum(axis=0)
        diagnostics.append({"time": t, "mass": float(both["m"].sum()), "momentum": p.tolist(),
                            "angular_momentum": [0.0, 0.0, -0.2 * (1 + 1e-4 * k)],
                            "kinetic_energy": 0.3, "internal_energy": 0.1 + 0.01 * k,
                            "potential_energy": -2.0 - 0.01 * k + 1e-5 * k, "total_energy": -1.6 + 1e-5 * k})
    summary = {"scene": "render_test", "units": PLANETARY.name, "diagnostics": diagnostics,
               "impact_history": [{"time": t, "disk_mass_lunar": 0.5 * k, "escaping_mass_lunar": 0.1 * k,
                                   "disk_iron_fraction": 0.05} for k, t in enumerate(TIMES)]}
    (out / "summary.json").write_text(json.dumps(summary))
    return out


def _image(path):
    img = imread(str(path))
    if img.dtype != np.uint8:
        img = np.round(img * 255).astype(np.uint8)
    return img[..., :3]


def _foreground(img):
    """Pixels that differ clearly from the background (the corner colour)."""
    bg = img[-1, -1].astype(int)
    return np.abs(img.astype(int) - bg).sum(axis=-1) > 60


def _distinct_colours(img, mask, min_share=0.02):
    """Colour clusters (4 levels per channel) holding at least ``min_share`` of the masked pixels."""
    q = (img[mask] // 64).astype(int)
    codes, counts = np.unique(q[:, 0] * 16 + q[:, 1] * 4 + q[:, 2], return_counts=True)
    return int((counts >= min_share * mask.sum()).sum())


def test_render_snapshot_material(run_dir, tmp_path):
    png = render.render_snapshot(snapshot_path(run_dir, 0), tmp_path / "mat.png", color="material", view="top",
                                 window_size=(640, 480))
    img = _image(png)
    assert img.shape == (480, 640, 3)
    assert img.astype(float).var() > 100.0  # not blank
    fg = _foreground(img)
    assert fg.mean() > 0.05
    assert _distinct_colours(img, fg) >= 2
    # the target's granite (orange) and the impactor's granite (light blue) are both visible from above
    r, g, b = (img[..., i].astype(int) for i in range(3))
    assert ((r > 180) & (b < 120) & fg).sum() > 200
    assert ((b > 180) & (r < 200) & fg).sum() > 200


def test_render_continuous_and_views(run_dir, tmp_path):
    for color, view in (("density", "side"), ("pressure", "oblique"), ("temperature", "top"), ("origin", "side")):
        png = render.render_snapshot(snapshot_path(run_dir, 1), tmp_path / f"{color}.png", color=color, view=view,
                                     window_size=(320, 240))
        assert _image(png).astype(float).var() > 50.0, color
    with pytest.raises(ValueError, match="color"):
        render.render_snapshot(snapshot_path(run_dir, 0), tmp_path / "x.png", color="speed")


def test_slice_renders_fewer_particles(run_dir, tmp_path):
    kw = dict(color="material", view="top", extent=2.5, window_size=(400, 300), point_size=4)
    full = _foreground(_image(render.render_snapshot(snapshot_path(run_dir, 0), tmp_path / "full.png", **kw)))
    sliced = _foreground(_image(render.render_snapshot(snapshot_path(run_dir, 0), tmp_path / "slice.png",
                                                       slice_width=0.1, **kw)))
    assert 0 < sliced.sum() < 0.8 * full.sum()


def test_render_run_movie(run_dir):
    frames, movie = render.render_run(run_dir, color="material", view="top", fps=5, window_size=(321, 241))
    assert len(frames) == len(list_snapshots(run_dir)) == len(TIMES)
    assert [f.name for f in frames] == ["0000.png", "0001.png", "0002.png"]
    shapes = {_image(f).shape for f in frames}
    assert shapes == {(242, 322, 3)}  # one fixed, even size
    assert movie == run_dir / "movie.mp4" and movie.stat().st_size > 0
    n_frames, _ = imageio_ffmpeg.count_frames_and_secs(str(movie))
    assert n_frames == len(TIMES)
    reader = imageio_ffmpeg.read_frames(str(movie))
    meta = next(reader)
    assert tuple(meta["size"]) == (322, 242)
    assert sum(1 for _ in reader) == len(TIMES)


def test_export_vtp_round_trip(run_dir, tmp_path):
    from taichi_sph.io import read_snapshot

    vtp = render.export_vtp(snapshot_path(run_dir, 2), tmp_path / "snap.vtp")
    mesh = pv.read(vtp)
    snap = read_snapshot(snapshot_path(run_dir, 2))
    assert mesh.n_points == 2 * N_BODY
    np.testing.assert_allclose(mesh.points, snap.particles["Coordinates"], rtol=1e-6)
    for name, a in snap.particles.items():
        if name != "Coordinates":
            np.testing.assert_array_equal(np.asarray(mesh.point_data[name]), a)
    assert float(mesh.field_data["Time"][0]) == pytest.approx(1.0)


def test_plot_run(run_dir):
    from taichi_sph.render.plots import plot_run

    pngs = plot_run(run_dir)
    assert sorted(p.name for p in pngs) == ["conservation.png", "impact.png", "profiles.png"]
    for p in pngs:
        assert p.parent == run_dir / "plots"
        assert _image(p).astype(float).var() > 10.0


def test_offscreen_backend_error_without_context(monkeypatch):
    """Headless Linux with neither EGL nor OSMesa: a RuntimeError with installation hints, not a crash."""
    from taichi_sph.render import particles

    monkeypatch.setattr(particles.sys, "platform", "linux")
    for var in ("VTK_DEFAULT_OPENGL_WINDOW", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(particles, "_probe", lambda window_class: False)
    particles.offscreen_backend.cache_clear()
    try:
        with pytest.raises(RuntimeError, match="libegl1"):
            particles.offscreen_backend()
    finally:
        particles.offscreen_backend.cache_clear()
