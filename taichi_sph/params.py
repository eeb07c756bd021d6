"""Scene parameters: declared with a default, a unit and an allowed range; checked before any kernel compiles."""
import math
from dataclasses import dataclass, field
from pathlib import Path

from . import integrators, kernels
from .units import parse_quantity


class ParameterError(ValueError):
    """Bad scene or parameter input; the CLI prints it on one line and exits with code 2."""


@dataclass(frozen=True)
class Param:
    """One scene parameter.

    ``unit``: the unit the value is stored in (a plain number means this unit; a
    string such as ``"9.3km/s"`` is converted); ``low``/``high``: inclusive range;
    ``choices``: allowed values for strings; ``kind``: float, int, str or bool.
    """

    name: str
    default: object
    doc: str = ""
    unit: str | None = None
    low: float | None = None
    high: float | None = None
    choices: tuple = field(default_factory=tuple)
    kind: type = float

    def allowed(self) -> str:
        if self.choices:
            return "one of " + ", ".join(map(str, self.choices))
        if self.kind is bool:
            return "true or false"
        if self.kind is str:
            return "a text (a file path where the description says so)"
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        unit = f" {self.unit}" if self.unit else ""
        return f"[{lo}, {hi}]{unit}"

    def parse(self, value):
        """Convert ``value`` (number or string) and check it against the allowed range."""
        if value is None and self.default is None:
            return None
        if isinstance(value, str) and value.lower() in ("none", "") and self.default is None:
            return None
        try:
            if self.kind is bool:
                out = value if isinstance(value, bool) else {"true": True, "1": True, "yes": True,
                                                           "false": False, "0": False, "no": False}[str(value).lower()]
            elif self.kind is str:
                out = str(value)
            else:
                out = parse_quantity(value, self.unit)
                if self.kind is int:
                    if not math.isfinite(out) or out != int(out):
                        raise ValueError("not a finite integer")
                    out = int(out)
        except (ValueError, KeyError, OverflowError) as exc:
            raise ParameterError(f"parameter {self.name}={value!r}: {exc}; allowed: {self.allowed()}") from None
        if self.choices and out not in self.choices:
            raise ParameterError(f"parameter {self.name}={value!r}: allowed values are {self.allowed()}")
        if self.kind in (int, float):
            if not math.isfinite(out) or (self.low is not None and out < self.low) or (
                self.high is not None and out > self.high
            ):
                raise ParameterError(f"parameter {self.name}={value!r} out of range: allowed {self.allowed()}")
        return out


#: Pair arithmetic of the direct-sum gravity (taichi_sph.gravity.direct.PRECISIONS).
GRAVITY_PRECISIONS = ("mixed", "f64")


#: How steps are chosen: one for all particles, or each its own power-of-two bin (integrators/leapfrog_bins.py).
TIMESTEPS = ("global", "individual")
LIMITER_FACTORS = (1, 2, 4, 8, 16)  # a step at most this many times its neighbours' (individual steps)
COURANT_DEFAULTS = {"monaghan": 0.3, "signal_velocity": 0.2}  # form -> C (hydro.sph.SPHHydro.courant_dt)
COURANT_FORMS = tuple(COURANT_DEFAULTS)


def gravity_precision(default="mixed"):
    """The parameter of every scene with self-gravity."""
    return Param("gravity_precision", default, "gravity pair arithmetic: mixed (f32 pairs, f64 sums) or f64",
                 choices=GRAVITY_PRECISIONS, kind=str)


#: Parameters every hydro scene accepts (numerics switches shared by all scenes); ``gravity=True``
#: adds :func:`gravity_precision`.
def eos_tables() -> Param:
    """The ``eos_tables`` parameter of the scenes with planetary materials (see :func:`check_eos_tables`)."""
    return Param("eos_tables", None, "folder holding the SESAME/ANEOS table files (default: WoMa's data "
                 "folder, from pip install -e '.[tables]')", kind=str)


def check_eos_tables(p: dict) -> None:
    """``eos_tables``, when given, must be a folder (also where no material needs a table: a mistyped
    path is refused rather than ignored)."""
    folder = p.get("eos_tables")
    if folder and not Path(folder).is_dir():
        raise ParameterError(f"parameter eos_tables={folder!r}: no such folder (a folder holding the SESAME/ANEOS "
                             "table files)")


def numerics(integrator="leapfrog", kernel="cubic_spline", n_snapshots=10, gravity=False, timestep="global",
             courant_form="monaghan"):
    """The numerical parameters of a scene (each scene's defaults as keywords). ``timestep=None``: individual
    steps with the leapfrog, global ones with the other integrators (:func:`integration`)."""
    by_integrator = " (default: individual with the leapfrog, global with the others)" if timestep is None else ""
    return [
        *([gravity_precision()] if gravity else []),
        *courant_params(courant_form),
        Param("integrator", integrator, "time integrator", choices=integrators.NAMES, kind=str),
        Param("timestep", timestep, "global (one step for all) or individual (power-of-two time bins; leapfrog)"
              + by_integrator, choices=TIMESTEPS, kind=str),
        Param("timestep_limiter", 4, "individual steps: a particle's step is at most this factor times its "
              "neighbours' (Saitoh & Makino 2009)", choices=LIMITER_FACTORS, kind=int),
        Param("kernel", kernel, "SPH kernel", choices=kernels.NAMES, kind=str),
        Param("n_snapshots", n_snapshots, "snapshots written after the initial one", low=1, high=10000, kind=int),
        Param("rtol", 1e-6, "relative tolerance of the adaptive integrators (rkf12, rkf45, auto)", low=1e-14, high=1.0),
        Param("atol", 1e-9, "absolute tolerance (in units of the state's typical scales)", low=0.0, high=1.0),
    ]


def courant_params(form):
    defaults = ", ".join(f"{k} {v:g}" for k, v in COURANT_DEFAULTS.items())
    return [
        Param("courant_form", form, "hydro time-step limit: monaghan, dt = C h / (c + 1.2 (alpha c + beta max mu)); "
              "signal_velocity, dt = 2 C H / max v_sig (SWIFT's, H the kernel support)", choices=COURANT_FORMS,
              kind=str),
        Param("courant", None, f"C of the hydro time-step limit (default per form: {defaults}; SWIFT's "
              "CFL_condition with signal_velocity)", low=1e-3, high=1.0),
    ]


def gas_dynamics(*, gamma=5.0 / 3.0, alpha=1.0, balsara=True, eta=1.2, dim_note="d"):
    """The parameters of an ideal-gas test problem: adiabatic index, viscosity and smoothing."""
    return [
        Param("gamma", gamma, "adiabatic index", low=1.01, high=3.0),
        Param("alpha", alpha, "artificial viscosity alpha (beta = 2 alpha)", low=0.0, high=10.0),
        Param("balsara", balsara, "Balsara switch", kind=bool),
        Param("eta", eta, f"smoothing-length factor h = eta (m/rho)^(1/{dim_note})", low=0.8, high=2.0),
    ]


def viscosity(p: dict):
    """The artificial viscosity from parameters made by :func:`gas_dynamics`."""
    from .hydro.viscosity import Viscosity

    return Viscosity(alpha=p["alpha"], beta=2.0 * p["alpha"], balsara=p["balsara"])


def integration(p: dict) -> dict:
    """The Physics keywords of the numerics (integrator, tolerances; gravity precision and the
    Courant limit where the scene has them), from parameters made by :func:`numerics`."""
    timestep = p["timestep"] or ("individual" if p["integrator"] == "leapfrog" else "global")
    out = {"integrator": p["integrator"], "rtol": p["rtol"], "atol": p["atol"], "timestep": timestep}
    for key in ("gravity_precision", "courant_form", "courant", "timestep_limiter"):
        if p.get(key) is not None:
            out[key] = p[key]
    return out


def resolve(params: list[Param], overrides: dict) -> dict:
    """Defaults updated with ``overrides`` (name -> value or string), every value checked."""
    known = {p.name: p for p in params}
    for key in overrides:
        if key not in known:
            raise ParameterError(f"unknown parameter {key!r}; allowed: {', '.join(known)}")
    out = {}
    for p in params:
        out[p.name] = p.parse(overrides[p.name]) if p.name in overrides else p.default
    return out


def parse_assignments(items) -> dict:
    """``["n=800", "t_end=0.2"]`` -> ``{"n": "800", "t_end": "0.2"}``."""
    out = {}
    for item in items or ():
        if "=" not in item:
            raise ParameterError(f"--set {item!r}: expected key=value")
        key, value = item.split("=", 1)
        key = key.strip()
        if key in out:
            raise ParameterError(f"--set {key}: given twice ({out[key]!r} and {value.strip()!r}); give it once")
        out[key] = value.strip()
    return out
