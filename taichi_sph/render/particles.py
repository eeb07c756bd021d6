"""Off-screen particle rendering of snapshots with PyVista/VTK, movies with imageio-ffmpeg.

Particles are drawn as shaded sphere sprites (``Plotter.add_points(...,
render_points_as_spheres=True)``, i.e. VTK's point-sprite path of
``vtkOpenGLPolyDataMapper``) under a parallel (orthographic) camera, so the
length scale bar is exact in every view. Overlays: a time label and a caption
(``Plotter.add_text``), a scale bar (``vtkActor2D`` with a
``vtkPolyDataMapper2D`` line in normalised viewport coordinates), a legend for
the categorical colourings (one ``add_text`` per entry, in its colour) and a scalar bar for the
continuous ones (``add_points(..., log_scale=True)`` for density and pressure).

Off-screen rendering
--------------------
Everything renders with ``pyvista.OFF_SCREEN = True``. VTK >= 9.4 picks its
OpenGL window class at run time (``VTK_DEFAULT_OPENGL_WINDOW``). On Linux
without ``DISPLAY``/``WAYLAND_DISPLAY`` this module probes, once per process
and in a subprocess (a failed VTK context can abort the process),
``vtkEGLRenderWindow`` (EGL, e.g. Mesa llvmpipe or an NVIDIA driver) and then
``vtkOSOpenGLRenderWindow`` (OSMesa), and selects the first that renders
(with ``DISPLAY`` set, VTK's own X -> EGL -> OSMesa fallback applies). A
machine without X therefore needs EGL (Debian/Ubuntu ``libegl1 libegl-mesa0
libgl1-mesa-dri``) or OSMesa (``libosmesa6``); no X server or Xvfb is needed
(``xvfb-run`` also works, and pyvista 0.49 no longer has ``start_xvfb``).
"""
from __future__ import annotations

import functools
import math
import os
import subprocess
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from taichi_sph.eos.materials import colour_family, describe_id
from taichi_sph.io.snapshot import Snapshot, list_snapshots, read_snapshot
from taichi_sph.units import R_EARTH

__all__ = ["COLOR_MODES", "VIEWS", "export_vtp", "offscreen_backend", "render_run", "render_snapshot", "view_settings",
           "write_movie"]

COLOR_MODES = ("material", "density", "pressure", "temperature", "origin")
VIEWS = ("top", "side", "oblique")

BACKGROUND = "#0c0c12"
VTK_FONT_FILE = 4  # vtkTextProperty font family "file" (vtkTextProperty.SetFontFamily(VTK_FONT_FILE))
TEXT_COLOR = "#f0f0f0"

#: Colour per (origin, family): the target warm/grey, the impactor blue; families not listed use ``_OTHER``.
_PALETTE = {
    0: {"iron": "#8a8a8a", "rock": "#f08a24", "water": "#3b6fd1", "H-He": "#e3c98b"},
    1: {"iron": "#5d7ea8", "rock": "#9fdcf7", "water": "#a48be8", "H-He": "#d8f0ff"},
}
_OTHER = ("#e8d44d", "#c77ddb", "#6fcf6f", "#ff6f91", "#56d6c2", "#b0b0ff")
_ORIGIN_NAME = {0: "target", 1: "impactor"}
_ORIGIN_COLOR = {0: "#f08a24", 1: "#9fdcf7"}

_FIELDS = {  # colour -> (dataset, label, log scale, colormap, SI conversion attribute of UnitSystem, SI unit)
    "density": ("Densities", "density", True, "viridis", "density", "kg/m^3"),
    "pressure": ("Pressures", "pressure", True, "plasma", "pressure", "Pa"),
    "temperature": ("Temperatures", "temperature", False, "inferno", None, "K"),
}


# ----------------------------------------------------------------------------- off-screen set-up

_PROBE = """
import os, sys
os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = sys.argv[1]
from vtkmodules.vtkRenderingCore import vtkRenderWindow, vtkRenderer
import vtkmodules.vtkRenderingOpenGL2
w = vtkRenderWindow()
w.SetOffScreenRendering(1)
w.SetSize(8, 8)
w.AddRenderer(vtkRenderer())
w.Render()
print(w.GetClassName())
"""


def _probe(window_class: str) -> bool:
    try:
        r = subprocess.run([sys.executable, "-c", _PROBE, window_class], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        return False
    return r.returncode == 0 and r.stdout.strip().endswith(window_class)


@functools.lru_cache(maxsize=1)
def offscreen_backend() -> str:
    """Set up off-screen rendering once; return what is used (a VTK window class, or 'default').

    Honours a ``VTK_DEFAULT_OPENGL_WINDOW`` already set. Raises RuntimeError
    with installation hints when nothing can render.
    """
    import pyvista as pv

    pv.OFF_SCREEN = True
    chosen = os.environ.get("VTK_DEFAULT_OPENGL_WINDOW")
    if chosen:
        return chosen
    if not sys.platform.startswith("linux") or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return "default"
    for window_class in ("vtkEGLRenderWindow", "vtkOSOpenGLRenderWindow"):
        if _probe(window_class):
            os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = window_class
            return window_class
    raise RuntimeError(
        "no off-screen OpenGL for VTK: no DISPLAY, and neither EGL nor OSMesa can create a context. "
        "Install EGL (Debian/Ubuntu: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri) or OSMesa "
        "(apt-get install libosmesa6), or run under xvfb-run.")


def _pv():
    offscreen_backend()
    import pyvista as pv

    return pv


# ----------------------------------------------------------------------------- data helpers


def _is_planetary(snap: Snapshot) -> bool:
    u = snap.units
    return math.isclose(u.time_s, 3600.0, rel_tol=1e-9) and math.isclose(u.length_m, R_EARTH, rel_tol=1e-9)


def _positions(snap: Snapshot) -> np.ndarray:
    x = np.asarray(snap.particles["Coordinates"], dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if x.shape[1] < 3:
        x = np.concatenate([x, np.zeros((len(x), 3 - x.shape[1]))], axis=1)
    return x


def _centre(snap: Snapshot, x: np.ndarray | None = None) -> np.ndarray:
    """Centre of mass (``Masses``; unweighted if missing or zero)."""
    x = _positions(snap) if x is None else x
    m = np.asarray(snap.particles.get("Masses", np.ones(len(x))), dtype=np.float64)
    if len(x) == 0:
        return np.zeros(3)
    if not np.all(np.isfinite(m)) or m.sum() <= 0:
        m = np.ones(len(x))
    return (m[:, None] * x).sum(axis=0) / m.sum()


def _view_basis(view: str) -> tuple[np.ndarray, np.ndarray]:
    """Unit vector from the focal point to the camera, and the view-up vector."""
    if view == "top":
        return np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    if view == "side":
        return np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    if view == "oblique":
        el = math.radians(35.0)
        return np.array([0.0, -math.cos(el), math.sin(el)]), np.array([0.0, math.sin(el), math.cos(el)])
    raise ValueError(f"view={view!r}: allowed views are {', '.join(VIEWS)}")


def _slice_axis(view: str) -> int:
    """Axis across which ``slice_width`` cuts: z (orbital plane) for top/oblique, y for side."""
    return 1 if view == "side" else 2


def _default_extent(x: np.ndarray, centre: np.ndarray, view: str, window_size) -> float:
    """Half-width that shows 1.25 x the 99th-percentile radius (in the image plane) in the smaller window dimension."""
    if len(x) == 0:
        return 1.0
    normal, up = _view_basis(view)
    right = np.cross(up, normal)
    d = x - centre
    r = np.hypot(d @ right, d @ up)
    r99 = float(np.percentile(r, 99.0))
    if not np.isfinite(r99) or r99 <= 0:
        r99 = float(np.max(r)) if np.max(r) > 0 else 1.0
    w, h = window_size
    return 1.25 * r99 * max(1.0, w / h)


def _field(snap: Snapshot, color: str) -> tuple[np.ndarray, str, bool, str]:
    """Values (SI unless the units are dimensionless), scalar-bar title, log flag, colormap."""
    dataset, label, log, cmap, conv, si_unit = _FIELDS[color]
    if dataset not in snap.particles:
        raise ValueError(f"color={color!r} needs the dataset {dataset!r}, which this snapshot lacks")
    v = np.asarray(snap.particles[dataset], dtype=np.float64)
    if conv is None:
        unit = si_unit
    elif snap.units.name == "dimensionless":
        unit = "code units"
    else:
        v = v * getattr(snap.units, conv)
        unit = si_unit
    return v, f"{label} [{unit}]", log, cmap


def _visible_cmap(name: str):
    """Matplotlib colormap ``name`` without its darkest 15 %, so low values stay visible on the dark background."""
    import matplotlib
    from matplotlib.colors import ListedColormap

    return ListedColormap(matplotlib.colormaps[name](np.linspace(0.15, 1.0, 256)), name=f"{name}_visible")


def _auto_clim(v: np.ndarray, log: bool) -> tuple[float, float]:
    v = v[np.isfinite(v)]
    if log:
        v = v[v > 0]
    if v.size == 0:
        return (1.0, 10.0) if log else (0.0, 1.0)
    lo, hi = (float(p) for p in np.percentile(v, [1.0, 99.5]))
    if hi <= lo:
        lo, hi = (lo / 2, lo * 2) if log else (lo - 0.5, hi + 0.5)
    return lo, hi


def _categories(snap: Snapshot, color: str) -> tuple[np.ndarray, list[tuple[str, str]]]:
    """Per-particle RGB (uint8) and legend entries ``(label, colour)`` for material or origin colouring."""
    from matplotlib.colors import to_rgb

    n = len(snap.particles["Coordinates"])
    origin = np.asarray(snap.particles.get("Origins", np.zeros(n)), dtype=np.int64)
    if color == "origin":
        keys = np.unique(origin)
        table = {int(o): (_ORIGIN_NAME.get(int(o), f"body {int(o)}"),
                          _ORIGIN_COLOR.get(int(o), _OTHER[int(o) % len(_OTHER)])) for o in keys}
        codes = origin
    else:
        mat = np.asarray(snap.particles.get("MaterialIDs", np.full(n, -1)), dtype=np.int64)
        pairs, codes = np.unique(np.stack([origin, mat], axis=1), axis=0, return_inverse=True)
        codes = codes.ravel()
        table = {}
        n_other = 0
        for k, (o, m) in enumerate(pairs.tolist()):
            family = colour_family(m)
            colour = _PALETTE.get(o, {}).get(family) if family else None
            if colour is None:
                colour = _OTHER[n_other % len(_OTHER)]
                n_other += 1
            body = _ORIGIN_NAME.get(o, f"body {o}")
            what = "all" if m < 0 else describe_id(m)
            table[k] = (f"{body} {what}", colour)
    lut = {k: np.round(np.array(to_rgb(c)) * 255).astype(np.uint8) for k, (_, c) in table.items()}
    rgb = np.zeros((n, 3), dtype=np.uint8)
    for k, c in lut.items():
        rgb[codes == k] = c
    return rgb, [table[k] for k in sorted(table)]


def _nice_length(target: float) -> float:
    """Largest 1, 2 or 5 x 10^k not above ``target``."""
    if target <= 0 or not np.isfinite(target):
        return 1.0
    k = math.floor(math.log10(target))
    for f in (5.0, 2.0, 1.0):
        if f * 10**k <= target:
            return f * 10**k
    return 10.0**k


def _fmt_number(x: float) -> str:
    return f"{x:g}"


def _font_file() -> str | None:
    """DejaVu Sans from matplotlib (has the Earth symbol); None lets VTK use its built-in font."""
    try:
        import matplotlib

        f = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
        return str(f) if f.is_file() else None
    except Exception:
        return None


def _auto_point_size(snap: Snapshot, n_visible: int, extent: float, window_size) -> float:
    """Sprite diameter in pixels: the median particle spacing (m/rho)^(1/3) at the view's scale,
    falling back to the particle count (0.3 H / N^(1/3)) where densities are unusable."""
    w, h = window_size
    px_per_unit = 0.5 * w / extent
    p = snap.particles
    size = float("nan")
    if "Masses" in p and "Densities" in p:
        m = np.asarray(p["Masses"], dtype=np.float64)
        rho = np.asarray(p["Densities"], dtype=np.float64)
        ok = (m > 0) & (rho > 0) & np.isfinite(m) & np.isfinite(rho)
        if ok.any():
            size = 0.9 * float(np.median((m[ok] / rho[ok]) ** (1.0 / 3.0))) * px_per_unit
    if not np.isfinite(size):
        size = 0.3 * h / max(n_visible, 1) ** (1.0 / 3.0)
    return float(np.clip(size, 1.0, 24.0))


def view_settings(snapshots: Sequence[str | os.PathLike | Snapshot], *, color: str = "material",
                  view: str = "top", window_size=(1024, 768)) -> dict:
    """Centre, extent and colour range covering several snapshots (one camera and scale for a movie)."""
    _view_basis(view)
    snaps = [s if isinstance(s, Snapshot) else read_snapshot(s) for s in snapshots]
    if not snaps:
        raise ValueError("view_settings: no snapshots")
    centre = np.mean([_centre(s) for s in snaps], axis=0)
    extent = max(_default_extent(_positions(s), centre, view, window_size) for s in snaps)
    out = {"center": centre, "extent": extent, "clim": None}
    if color in _FIELDS:
        lims = [_auto_clim(*(_field(s, color)[0], _FIELDS[color][2])) for s in snaps]
        out["clim"] = (min(l for l, _ in lims), max(h for _, h in lims))
    return out


# ----------------------------------------------------------------------------- rendering


def _fs(points: float, window_size) -> int:
    """Font size scaled with the window height (sizes are chosen for 768 pixels)."""
    return max(6, int(round(points * window_size[1] / 768.0)))


def _legend(plotter, entries, window_size, font_file) -> None:
    """Categorical legend in the lower right: one right-justified line per entry in its colour (add_text)."""
    w, h = window_size
    fs = _fs(13, window_size)
    dy = 2.3 * fs
    bullet = " \u25cf" if font_file else " *"
    for k, (label, colour) in enumerate(reversed(entries)):
        actor = plotter.add_text(label + bullet, position=(w - 0.015 * w, 0.03 * h + k * dy), font_size=fs,
                                 color=colour, font_file=font_file)
        actor.GetTextProperty().SetJustificationToRight()


def _scale_bar(pv, plotter, length_px: float, label: str, window_size, font_file) -> None:
    """Horizontal bar ``length_px`` long in the lower left, drawn as a 2D actor (vtkPolyDataMapper2D)."""
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
    from vtkmodules.vtkRenderingCore import vtkActor2D, vtkCoordinate, vtkPolyDataMapper2D

    w, h = window_size
    x0, y0 = 0.04, 0.06
    x1 = x0 + length_px / w
    tick = 0.012
    pts = vtkPoints()
    for x, y in ((x0, y0), (x1, y0), (x0, y0 - tick), (x0, y0 + tick), (x1, y0 - tick), (x1, y0 + tick)):
        pts.InsertNextPoint(x, y, 0.0)
    lines = vtkCellArray()
    for a, b in ((0, 1), (2, 3), (4, 5)):
        lines.InsertNextCell(2)
        lines.InsertCellPoint(a)
        lines.InsertCellPoint(b)
    poly = vtkPolyData()
    poly.SetPoints(pts)
    poly.SetLines(lines)
    coord = vtkCoordinate()
    coord.SetCoordinateSystemToNormalizedViewport()
    mapper = vtkPolyDataMapper2D()
    mapper.SetInputData(poly)
    mapper.SetTransformCoordinate(coord)
    actor = vtkActor2D()
    actor.SetMapper(mapper)
    actor.GetProperty().SetColor(pv.Color(TEXT_COLOR).float_rgb)
    actor.GetProperty().SetLineWidth(3)
    plotter.add_actor(actor, reset_camera=False)
    plotter.add_text(label, position=(x0 * w, (y0 + 0.025) * h), font_size=_fs(12, window_size), color=TEXT_COLOR,
                     font_file=font_file)


def render_snapshot(
    path: str | os.PathLike,
    png: str | os.PathLike,
    *,
    color: str = "material",
    view: str = "top",
    slice_width: float | None = None,
    clim: tuple[float, float] | None = None,
    extent: float | None = None,
    window_size: tuple[int, int] = (1024, 768),
    point_size: float | None = None,
    center: Sequence[float] | None = None,
) -> Path:
    """Render one snapshot to ``png`` off-screen and return its path.

    ``color``: ``material`` (categorical, MaterialIDs x Origins: target iron
    grey, target granite orange, impactor iron blue-grey, impactor granite
    light blue, ...), ``origin``, or the continuous ``density``/``pressure``
    (log scale) and ``temperature`` (linear), shown in SI (kg/m^3, Pa, K; code
    units for dimensionless runs). ``clim`` fixes the colour range in those
    units. ``view``: ``top`` (down the z axis onto the x-y orbital plane),
    ``side`` (along +y, z up) or ``oblique`` (35 degrees above the plane).
    ``slice_width``: keep only particles within ``slice_width/2`` of the view
    centre across the orbital plane (|z - z_c|; |y - y_c| for ``side``), in the
    snapshot's length unit. ``extent``: half-width of the view (default: the
    99th-percentile radius about the centre of mass fits the window).
    ``center``: view centre (default: centre of mass). ``point_size``: sprite
    diameter in pixels (default from the particles' spacing at the view scale).
    Uses ``pyvista.Plotter(off_screen=True)``, ``add_points``,
    ``enable_parallel_projection``, ``add_text``,
    ``Plotter.screenshot``.
    """
    if color not in COLOR_MODES:
        raise ValueError(f"color={color!r}: allowed values are {', '.join(COLOR_MODES)}")
    normal, up = _view_basis(view)
    snap = read_snapshot(path)
    return _render(snap, Path(png), color=color, view=view, normal=normal, up=up, slice_width=slice_width,
                   clim=clim, extent=extent, window_size=tuple(int(v) for v in window_size),
                   point_size=point_size, center=center, caption=Path(path).stem)


def _render(snap, png, *, color, view, normal, up, slice_width, clim, extent, window_size, point_size, center,
            caption):
    pv = _pv()
    x = _positions(snap)
    c = _centre(snap, x) if center is None else np.asarray(center, dtype=np.float64).reshape(3)
    keep = np.ones(len(x), dtype=bool)
    if slice_width is not None:
        if not (slice_width > 0):
            raise ValueError(f"slice_width must be > 0, got {slice_width!r}")
        keep = np.abs(x[:, _slice_axis(view)] - c[_slice_axis(view)]) < 0.5 * slice_width
    keep &= np.all(np.isfinite(x), axis=1)
    if extent is None:
        extent = _default_extent(x[keep] if keep.any() else x, c, view, window_size)
    if not (extent > 0):
        raise ValueError(f"extent must be > 0, got {extent!r}")
    w, h = window_size
    n_vis = int(keep.sum())
    if point_size is None:
        point_size = _auto_point_size(snap, n_vis, extent, window_size)
    font_file = _font_file()

    p = pv.Plotter(off_screen=True, window_size=window_size)
    try:
        p.set_background(BACKGROUND)
        if n_vis:
            cloud = pv.PolyData(x[keep])
            style = dict(render_points_as_spheres=True, point_size=point_size, lighting=True,
                         ambient=0.35, diffuse=0.75, specular=0.15, reset_camera=False)
            if color in _FIELDS:
                values, title, log, cmap = _field(snap, color)
                lim = tuple(clim) if clim is not None else _auto_clim(values, log)
                v = values[keep]
                if log:
                    v = np.where(v > 0, v, lim[0])  # non-positive pressures (tension) at the floor
                cloud.point_data[color] = v
                p.add_points(cloud, scalars=color, cmap=_visible_cmap(cmap), clim=lim, log_scale=log, **style,
                             scalar_bar_args=dict(title=title, color=TEXT_COLOR, vertical=True,
                                                  position_x=0.86, position_y=0.2, width=0.07, height=0.6,
                                                  title_font_size=_fs(24, window_size),
                                                  label_font_size=_fs(20, window_size), fmt="%.2g",
                                                  unconstrained_font_size=True))
                if font_file:
                    for bar in p.scalar_bars.values():
                        for prop in (bar.GetTitleTextProperty(), bar.GetLabelTextProperty()):
                            prop.SetFontFamily(VTK_FONT_FILE)
                            prop.SetFontFile(font_file)
            else:
                rgb, legend = _categories(snap, color)
                cloud.point_data["rgb"] = rgb[keep]
                p.add_points(cloud, scalars="rgb", rgb=True, **style)
                _legend(p, legend, window_size, font_file)
        # camera: parallel projection, half-height = extent * h / w
        cam = p.camera
        dist = 10.0 * extent + 1.0
        cam.focal_point = tuple(c)
        cam.position = tuple(c + dist * normal)
        cam.up = tuple(up)
        p.enable_parallel_projection()
        cam.parallel_scale = extent * h / w
        if n_vis:
            depth = (x[keep] - c) @ normal
            cam.clipping_range = (max(dist - depth.max() - extent, 1e-6 * dist), dist - depth.min() + extent)
        # labels
        planetary = _is_planetary(snap)
        t_label = f"t = {snap.time:.2f} h" if planetary else f"t = {snap.time:.4g}"
        p.add_text(t_label, position=(0.015 * w, h - 0.075 * h), font_size=_fs(20, window_size), color=TEXT_COLOR,
                   font_file=font_file)
        sub = f"{caption}   {color}, {view} view   N = {n_vis}"
        if slice_width is not None:
            sub += f"   slice {_fmt_number(slice_width)} thick in {'yz'[_slice_axis(view) - 1]}"  # VTK text drops '|'
        p.add_text(sub, position=(0.015 * w, h - 0.115 * h), font_size=_fs(11, window_size), color=TEXT_COLOR,
                   font_file=font_file)
        bar = _nice_length(0.4 * extent)
        if planetary:
            km = bar * R_EARTH / 1e3
            label = f"{_fmt_number(bar)} R\u2295 ({km:,.0f} km)" if font_file else f"{_fmt_number(bar)} R_earth"
        else:
            label = f"{_fmt_number(bar)} (code length)"
        _scale_bar(pv, p, bar * 0.5 * w / extent, label, window_size, font_file)
        png.parent.mkdir(parents=True, exist_ok=True)
        p.screenshot(str(png), window_size=window_size, return_img=False)
    finally:
        p.close()
    return png


def _even_frame(img: np.ndarray) -> np.ndarray:
    """RGB uint8 with even height and width (H.264 with yuv420p), by repeating the last row/column."""
    img = np.asarray(img)
    if img.dtype != np.uint8:
        img = np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8) if img.dtype.kind == "f" else img.astype(np.uint8)
    img = img[..., :3]
    if img.shape[0] % 2:
        img = np.concatenate([img, img[-1:]], axis=0)
    if img.shape[1] % 2:
        img = np.concatenate([img, img[:, -1:]], axis=1)
    return np.ascontiguousarray(img)


def write_movie(frames: Sequence[str | os.PathLike], movie: str | os.PathLike, *, fps: float = 10) -> Path:
    """Encode PNG frames (same size) to H.264 MP4 with ``imageio_ffmpeg.write_frames`` (yuv420p, even sizes)."""
    import imageio_ffmpeg
    from matplotlib.image import imread

    movie = Path(movie)
    if not frames:
        raise ValueError("write_movie: no frames")
    first = _even_frame(imread(str(frames[0])))
    h, w = first.shape[:2]
    writer = imageio_ffmpeg.write_frames(str(movie), (w, h), fps=fps, codec="libx264", pix_fmt_in="rgb24",
                                         pix_fmt_out="yuv420p", macro_block_size=1, quality=None,
                                         ffmpeg_log_level="error", output_params=["-crf", "20"])
    writer.send(None)
    try:
        for k, f in enumerate(frames):
            img = first if k == 0 else _even_frame(imread(str(f)))
            if img.shape[:2] != (h, w):
                raise ValueError(f"write_movie: frame {f} is {img.shape[1]}x{img.shape[0]}, expected {w}x{h}")
            writer.send(img)
    finally:
        writer.close()
    return movie


def render_run(
    run_dir: str | os.PathLike,
    *,
    color: str = "material",
    view: str = "top",
    slice_width: float | None = None,
    fps: float = 10,
    window_size: tuple[int, int] = (1024, 768),
    point_size: float | None = None,
) -> tuple[list[Path], Path]:
    """Render every snapshot of ``run_dir`` to ``run_dir/frames/NNNN.png`` and encode ``run_dir/movie.mp4``.

    One camera (centre of mass averaged over the snapshots, extent covering the
    99th-percentile radius of every snapshot), one colour range and one sprite
    size (from the first snapshot) hold for the whole movie; all snapshots are
    read first to find them. One frame per snapshot, ``fps`` frames a second.
    An unreadable snapshot is skipped with a warning naming it (``skipped`` in
    the log); none readable is a ValueError. Returns ``(frame paths, movie path)``.
    """
    if color not in COLOR_MODES:
        raise ValueError(f"color={color!r}: allowed values are {', '.join(COLOR_MODES)}")
    normal, up = _view_basis(view)
    run_dir = Path(run_dir)
    paths = list_snapshots(run_dir)
    if not paths:
        raise ValueError(f"render_run: no snapshot_NNNN.hdf5 in {run_dir}")
    window_size = tuple(int(v) + (int(v) % 2) for v in window_size)  # even, for H.264
    readable, snaps = [], []
    for p in paths:
        try:
            snaps.append(read_snapshot(p))
            readable.append(p)
        except (OSError, ValueError, KeyError) as exc:
            warnings.warn(f"render_run: skipped {p}: {exc}", stacklevel=2)
    if not snaps:
        raise ValueError(f"render_run: no readable snapshot in {run_dir}")
    paths = readable
    vs = view_settings(snaps, color=color, view=view, window_size=window_size)
    if point_size is None:
        point_size = _auto_point_size(snaps[0], len(snaps[0].particles["Coordinates"]), vs["extent"], window_size)
    frames_dir = run_dir / "frames"
    frames_dir.mkdir(parents=True, exist_ok=True)
    for stale in frames_dir.glob("[0-9][0-9][0-9][0-9].png"):  # frames of an earlier, longer render
        stale.unlink()
    frames = []
    for k, (path, snap) in enumerate(zip(paths, snaps)):
        frames.append(_render(snap, frames_dir / f"{k:04d}.png", color=color, view=view, normal=normal, up=up,
                              slice_width=slice_width, clim=vs["clim"], extent=vs["extent"],
                              window_size=window_size, point_size=point_size, center=vs["center"],
                              caption=path.stem))
    movie = write_movie(frames, run_dir / "movie.mp4", fps=fps)
    return frames, movie


# ----------------------------------------------------------------------------- ParaView export


def export_vtp(snapshot_path: str | os.PathLike, vtp_path: str | os.PathLike) -> Path:
    """Write a snapshot as VTK PolyData (``.vtp``, binary) for ParaView and return the path.

    Points are the Coordinates (3 components); every PartType0 dataset becomes
    a point array under its SWIFT name (vectors padded to 3 components); field
    data carry ``Time`` and the unit system. Uses ``pyvista.PolyData`` and
    ``PolyData.save`` (vtkXMLPolyDataWriter).
    """
    import pyvista as pv  # no OpenGL needed

    snap = read_snapshot(snapshot_path)
    x = _positions(snap)
    cloud = pv.PolyData(x)
    n = len(x)
    for name, a in snap.particles.items():
        if name == "Coordinates":
            continue
        a = np.asarray(a)
        if a.shape[:1] != (n,):
            continue
        if a.ndim == 2 and name in ("Velocities", "Accelerations") and a.shape[1] < 3:
            a = np.concatenate([a, np.zeros((n, 3 - a.shape[1]), dtype=a.dtype)], axis=1)
        cloud.point_data[name] = np.ascontiguousarray(a)
    cloud.field_data["Time"] = np.array([snap.time])
    cloud.field_data["Units"] = np.array([snap.units.name])
    cloud.field_data["UnitsSI"] = np.array([snap.units.length_m, snap.units.mass_kg, snap.units.time_s])
    vtp_path = Path(vtp_path)
    vtp_path.parent.mkdir(parents=True, exist_ok=True)
    cloud.save(str(vtp_path), binary=True)
    return vtp_path
