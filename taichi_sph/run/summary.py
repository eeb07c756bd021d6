"""Conservation measured between two diagnostics of a run (summary.json's "conservation")."""
import numpy as np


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
