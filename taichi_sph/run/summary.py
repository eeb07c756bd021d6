"""summary.json: what a run did, and the conservation measured between its first and last diagnostics."""
import math

import numpy as np

from .provenance import __version__


def relative_change(first: dict, last: dict, peaks: dict, periodic=False) -> dict:
    """Relative change of the conserved quantities between two diagnostics.

    Mass and energy relative to their initial magnitude; linear and angular
    momentum relative to |initial value|, or, when that is below 1% of the
    run's largest sum of |m v| (|m r x v|), relative to that sum. A periodic box
    does not conserve angular momentum (None).
    """
    def vec_change(key, scale_key):
        d = np.linalg.norm(np.subtract(last[key], first[key]))
        ref = max(np.linalg.norm(first[key]), 0.01 * peaks[scale_key])
        return float(d / ref) if ref > 0 else 0.0

    e0 = first["total_energy"]
    return {
        "mass": abs(last["mass"] - first["mass"]) / first["mass"],
        "momentum": vec_change("momentum", "momentum_scale"),
        "angular_momentum": None if periodic else vec_change("angular_momentum", "angular_momentum_scale"),
        "energy": abs(last["total_energy"] - e0) / abs(e0) if e0 else abs(last["total_energy"]),
    }


def run_summary(sim, t_end: float, wall: float, status: str, failure) -> dict:
    """summary.json of a :class:`~taichi_sph.run.simulation.Simulation`: what ran (scene, parameters,
    modules, time-step settings, counters), how it ended (status, failure), its cost, the conservation
    between its first and last diagnostics, and the last value and history of each monitor."""
    physics = sim.system.physics
    history = sim.history
    peaks = ({k: max(h[k] for h in history) for k in ("momentum_scale", "angular_momentum_scale")}
             if history else {})
    summary = {
        "scene": sim.name,
        "status": status,
        "parameters": sim.parameters,
        "n_particles": sim.system.n,
        "dim": physics.dim,
        "steps": sim.steps,
        "t": sim.t,
        "t_end": t_end,
        "wall_time_s": wall,
        "steps_per_s": sim.steps / wall if wall > 0 else None,
        "arch": sim.backend.arch,
        "precision": sim.backend.precision,
        "units": sim.setup.units.name,
        "modules": physics.modules(),
        "time_step": physics.time_step_settings(),
        "gravity_precision": physics.gravity_precision if physics.gravity_softening else None,
        "counters": sim.integrator.counters(),
        "dt_min": sim.dt_min_seen if math.isfinite(sim.dt_min_seen) else None,
        "conservation": relative_change(history[0], history[-1], peaks, periodic=any(physics.box))
        if len(history) > 1 else None,
        "diagnostics": history,
        "snapshots": sim.snapshots,
        "restarts": sim.restarts,
        "version": __version__,
    }
    hyd = sim.system.hydro
    if hyd is not None:
        summary["eos"] = physics.eos.describe()
        summary["smoothing"] = {"eta": hyd.eta, "kernel_support_h": hyd.support,
                                "mean_neighbours": float(np.mean(sim.system.p.get("n_ngb"))),
                                "h_max": physics.h_max if math.isfinite(physics.h_max) else None,
                                "n_at_h_max": hyd.n_capped}
    if sim.setup.notes:
        summary["setup"] = sim.setup.notes
    if failure:
        summary["failure"] = failure
    for name, series in sim.monitor_history.items():
        summary[name] = {k: v for k, v in series[-1].items() if k != "time"}
        summary[name + "_history"] = series
    return summary
