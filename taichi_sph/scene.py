"""Scenes: Python files in ``scenes/`` that define a problem.

A scene file declares

* ``DESCRIPTION`` -- one line for ``taichi-sph scenes``;
* ``PARAMETERS`` -- a list of :class:`~taichi_sph.params.Param` (defaults, units, ranges);
* ``setup(p) -> Setup`` -- given the resolved parameters, the physics switches and the
  initial particles (numpy, internal units), and ``monitors`` such as ``error``,
  the scene's metrics against its exact solution;
* optionally ``check(p)`` -- constraints between resolved parameters, raising
  :class:`~taichi_sph.params.ParameterError`; :meth:`Scene.resolve` calls it, so bad input is
  refused before anything is built or compiled.

and ends with ``if __name__ == "__main__": taichi_sph.cli.scene_main(__file__)`` so it
also runs as a script.
"""
import importlib.util
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .params import ParameterError, resolve
from .physics import Physics
from .units import DIMENSIONLESS, UnitSystem


@dataclass
class Setup:
    """A problem ready to run. ``particles`` keys: x, v, m, h, and u, mat, origin where used."""

    physics: Physics
    particles: dict[str, np.ndarray]
    t_end: float
    units: UnitSystem = DIMENSIONLESS
    n_snapshots: int = 10
    #: name -> f(particles, t) -> dict, evaluated at every snapshot time; the last value
    #: goes to summary[name], the series to summary[name + "_history"]. "error" holds a
    #: verification scene's metrics against its exact solution, "impact" the disk analysis.
    monitors: dict[str, Callable] = field(default_factory=dict)
    notes: dict = field(default_factory=dict)


def scene_dirs() -> list[Path]:
    """Where scenes are looked for: $TAICHI_SPH_SCENES (':'-separated), ./scenes, the repository's scenes/."""
    dirs = [Path(d) for d in os.environ.get("TAICHI_SPH_SCENES", "").split(os.pathsep) if d]
    dirs += [Path.cwd() / "scenes", Path(__file__).resolve().parents[1] / "scenes"]
    seen, out = set(), []
    for d in dirs:
        if d.is_dir() and d.resolve() not in seen:
            seen.add(d.resolve())
            out.append(d)
    return out


def available_scenes() -> dict[str, Path]:
    found = {}
    for d in scene_dirs():
        for f in sorted(d.glob("*.py")):
            if not f.name.startswith("_"):
                found.setdefault(f.stem, f)
    return found


class Scene:
    """A loaded scene file."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.name = self.path.stem
        spec = importlib.util.spec_from_file_location(f"taichi_sph_scene_{self.name}", self.path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        self.module = module
        self.description = getattr(module, "DESCRIPTION", "")
        self.parameters = list(module.PARAMETERS)
        self._check = getattr(module, "check", None)

    def resolve(self, overrides: dict) -> dict:
        params = resolve(self.parameters, overrides)
        if self._check is not None:
            self._check(params)
        return params

    def setup(self, params: dict) -> Setup:
        return self.module.setup(params)


def load_scene(name_or_path) -> Scene:
    """A scene by name (see :func:`available_scenes`) or by file path."""
    path = Path(str(name_or_path))
    if path.suffix == ".py" and path.exists():
        return Scene(path)
    scenes = available_scenes()
    if str(name_or_path) not in scenes:
        raise ParameterError(f"unknown scene {name_or_path!r}; available: {', '.join(scenes) or '(none found)'}")
    return Scene(scenes[str(name_or_path)])
