"""Stiff and extreme cases: does a run complete with bounded energy error, or stop with a clear diagnostic?

Each case builds a :class:`~taichi_sph.scene.Setup` (from a scene or by hand) at a
size given by ``scale`` (1 = the report's size, smaller for tests) and
:func:`run_case` returns a record: ``completed`` (or the failure message, which
names the particle, its state and the limiting criterion), the relative energy
error, the smallest time step and the wall time. ``tools/stability_report.py``
writes the table of all cases to ``docs/stability.md``; ``tests/test_stability.py``
asserts each case's outcome.
"""
import math
import time

import numpy as np

from taichi_sph.errors import RunFailure
from taichi_sph.units import PLANETARY, R_EARTH


def _scene_setup(name, **params):
    from taichi_sph.scene import load_scene

    scene = load_scene(name)
    return scene.setup(scene.resolve(params)), scene.resolve(params)


def _impact(scale, **params):
    return _scene_setup("benz1986", n=max(400, int(3008 * scale)), n_snapshots=2, **params)


def _tillotson_block(material, rho_factor, u, n_side, low_density, contrast_with=None, contrast=None):
    """A cube of Tillotson material at rho_factor * rho0 with specific energy u (J/kg), in vacuum, no gravity.

    With ``contrast_with``, the cube's right half is that material at 1/contrast of the cube's density.
    """
    from taichi_sph.eos.materials import material as lookup
    from taichi_sph.eos.tillotson import Tillotson
    from taichi_sph.ic.lattice import cubic_lattice
    from taichi_sph.physics import Physics
    from taichi_sph.scene import Setup

    units = PLANETARY
    mat = lookup(material)
    rho = rho_factor * mat.rho0 / units.density
    side = 0.2  # R_earth
    x = cubic_lattice(n_side, (0, 0, 0), (side, side, side))
    dx = side / n_side
    m = np.full(len(x), rho * dx**3)
    mats = np.full(len(x), mat.mat_id, dtype=np.int32)
    materials = [mat.mat_id]
    if contrast_with:
        other = lookup(contrast_with)
        right = x[:, 0] > side / 2
        m[right] /= contrast
        mats[right] = other.mat_id
        materials.append(other.mat_id)
    u_int = np.full(len(x), u / units.specific_energy)
    physics = Physics(dim=3, eos=Tillotson(materials, low_density=low_density), G=units.G, h_max=side)
    parts = {"x": x, "v": np.zeros_like(x), "m": m, "h": np.full(len(x), 1.2 * dx), "u": u_int, "mat": mats}
    return Setup(physics=physics, particles=parts, t_end=0.05, units=units, n_snapshots=2), {
        "material": material, "rho_factor": rho_factor, "u_J_kg": u, "low_density": low_density}


def _ejecta(scale):
    """A settled planet plus one particle at 990 R_E flying outward at 50 km/s: hash cells, h cap, time step."""
    setup, params = _scene_setup("planet", n=max(300, int(1000 * scale)), t_end=0.5, n_snapshots=1)
    p = dict(setup.particles)
    far = {k: v[:1].copy() for k, v in p.items()}
    far["x"][0] = [990.0, 0.0, 0.0]
    far["v"][0] = [50e3 / PLANETARY.velocity, 0.0, 0.0]
    setup.particles = {k: np.concatenate([p[k], far[k]]) for k in p}
    setup.physics.h_max = 0.5 * R_EARTH / PLANETARY.length_m
    return setup, dict(params, far_particle_R_E=990)


def _collapse(scale):
    """A Sod tube whose time-step floor is set above its Courant step: must stop naming the particle."""
    setup, params = _scene_setup("sod", n=max(50, int(200 * scale)))
    setup.physics.dt_min = 1e-2
    return setup, dict(params, dt_min=1e-2)


def _nan(scale):
    """A Sod tube with one NaN internal energy: refused before the first step, naming particle 7."""
    setup, params = _scene_setup("sod", n=max(50, int(200 * scale)))
    setup.particles["u"] = setup.particles["u"].copy()
    setup.particles["u"][7] = np.nan
    return setup, params


CASES = {
    "toro_strong_shock": lambda s: _scene_setup("toro", test=3, n=max(100, int(400 * s))),
    "toro_123_near_vacuum": lambda s: _scene_setup("toro", test=2, n=max(100, int(400 * s))),
    "noh_3d": lambda s: _scene_setup("noh", n=max(12, int(30 * s)), t_end=0.3),
    "impact_head_on_40kms": lambda s: _impact(s, b=0.0, v_imp="40km/s", t_before="0.2h", t_end=f"{0.2 + 0.6 * s}h"),
    "impact_grazing_b0.9": lambda s: _impact(s, b=0.9, t_before="0.5h", t_end=f"{0.5 + 2.0 * s}h"),
    "granite_tension_tension": lambda s: _tillotson_block("granite", 0.9, 1e5, max(8, int(16 * s)), "tension"),
    "granite_tension_floor": lambda s: _tillotson_block("granite", 0.9, 1e5, max(8, int(16 * s)), "floor"),
    "granite_tension_cut": lambda s: _tillotson_block("granite", 0.9, 1e5, max(8, int(16 * s)), "cut"),
    "iron_vacuum": lambda s: _tillotson_block("iron", 1.0, 1e6, max(8, int(16 * s)), "tension"),
    "iron_granite_contrast_3": lambda s: _tillotson_block("iron", 1.0, 1e5, max(8, int(16 * s)), "tension",
                                                          contrast_with="granite", contrast=3.0),
    "iron_granite_contrast_1e4": lambda s: _tillotson_block("iron", 1.0, 1e5, max(8, int(16 * s)), "floor",
                                                            contrast_with="granite", contrast=1e4),
    "ejecta_to_1000_R_E": _ejecta,
    "timestep_collapse": _collapse,
    "nan_in_state": _nan,
}


def run_case(name, scale=1.0, out=None) -> dict:
    """Run one case; the record says whether it completed, or how it stopped."""
    from taichi_sph.run.simulation import Simulation

    setup, params = CASES[name](scale)
    try:
        sim = Simulation(setup, name=name, parameters=params, progress=False)
    except ValueError as exc:  # initial particles rejected before any step (check_particles)
        why = str(exc).split(": ", 1)[-1].replace(": ", ", ")  # without the "scene NAME: " prefix
        return {"case": name, "n_particles": len(setup.particles["m"]), "completed": False,
                "failure": f"refused before the first step ({why})",
                "steps": 0, "energy_error": None, "dt_min": None, "wall_time_s": 0.0, "finite": False}
    t0 = time.perf_counter()
    record = {"case": name, "n_particles": sim.system.n}
    try:
        summary = sim.run(out=out)
        record.update(completed=True, energy_error=summary["conservation"]["energy"], dt_min=summary["dt_min"],
                      steps=summary["steps"], failure=None, n_at_h_max=(summary.get("smoothing") or {}).get("n_at_h_max"))
    except RunFailure as exc:
        record.update(completed=False, failure=str(exc), steps=sim.steps, energy_error=None,
                      dt_min=getattr(sim, "dt_min_seen", None))
    record["wall_time_s"] = time.perf_counter() - t0
    record["finite"] = bool(np.all([np.all(np.isfinite(v)) for v in sim.particles().values()
                                    if np.issubdtype(np.asarray(v).dtype, np.floating)]))
    if math.isfinite(record.get("energy_error") or math.nan):
        record["energy_error"] = float(record["energy_error"])
    return record
