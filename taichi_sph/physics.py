"""What a run builds: the compile-time physics switches of a scene.

A :class:`Physics` object is the one place a scene says which modules exist
(hydro or not, which EOS and kernel, gravity or not, periodic axes, the
integrator). Kernels test these with ``ti.static`` so a module that is off is
neither compiled nor allocated.
"""
import math
from dataclasses import dataclass, field

from .eos.base import EquationOfState
from .gravity import NAMES as GRAVITY_SOLVERS
from .hydro.viscosity import Viscosity
from .params import COURANT_DEFAULTS, COURANT_FORMS, LIMITER_FACTORS, TIMESTEPS


@dataclass
class Physics:
    dim: int = 3
    hydro: bool = True
    eos: EquationOfState | None = None
    kernel: str = "cubic_spline"
    eta: float | None = None  # h = eta (m/rho)^(1/d); None: the kernel's default
    viscosity: Viscosity | None = field(default_factory=Viscosity)
    gravity_softening: str | None = None  # self-gravity softened by this kernel ("cubic_spline", "exponential")
    G: float = 1.0  # Newton's constant in internal units
    gravity_precision: str = "mixed"  # direct-sum pair arithmetic (gravity.direct.PRECISIONS; checked there)
    gravity_solver: str = "direct"  # a name of taichi_sph.gravity.REGISTRY
    box: tuple = (0.0, 0.0, 0.0)  # periodic length per axis; 0 = open
    h_max: float = math.inf  # smoothing-length cap (internal units)
    integrator: str = "leapfrog"
    timestep: str = "global"  # "global": one step for all; "individual": power-of-two time bins (leapfrog, hydro)
    timestep_limiter: int = 4  # individual steps: a step at most this factor times the neighbours' (a power of 2)
    courant: float | None = None  # C of the hydro limit (SPHHydro.courant_dt); None: the form's default
    courant_form: str = "monaghan"  # "monaghan" (Monaghan 1992, C = 0.3) or "signal_velocity" (SWIFT's, C = 0.2)
    accel_factor: float = 0.3  # dt <= accel_factor sqrt(h / |a|)
    dt_min: float = 0.0  # a step below this floor stops the run (internal time units)
    dt_max: float = math.inf  # a cap on the global step (internal time units)
    rtol: float = 1e-6  # relative tolerance of the adaptive integrators (rkf12, rkf45, auto)
    atol: float = 1e-9  # absolute tolerance, in units of the state's typical magnitudes (integrators/rkf.py)
    damping: float = 0.0  # relaxation: a -= damping * v (1/time), 0 in a real run
    # Relaxation of a body towards its profile's thermal state (at most one; both off in a real run):
    # fixed_temperature (K): u = u_cold(rho) + C_V T at every evaluation and du/dt = 0 (an EOS with
    # a temperature, Tillotson); fixed_energy: du/dt = 0, u keeps its initial values. The isothermal /
    # uniform-u analogues of SWIFT's --enable-planetary-fixed-entropy settling (SWIFT docs, Planetary
    # initial conditions): the settling's viscous and PdV heating cannot change the thermal profile.
    fixed_temperature: float | None = None
    fixed_energy: bool = False
    # Smoothing lengths held at their initial values (the seed's choice, Benz 1986): rho = sum m W(h_i),
    # Omega = 1, no h iteration and no dh/dt drift.
    fixed_h: bool = False
    # Every this many steps the particle arrays are sorted by neighbour-grid cell (System.reorder),
    # so a neighbour gather reads nearby memory; 0: never (hydro runs only; physics unchanged).
    reorder_every: int = 10

    def __post_init__(self):
        if self.dim not in (1, 2, 3):
            raise ValueError(f"dim={self.dim}: allowed values are 1, 2, 3")
        if self.hydro and self.eos is None:
            raise ValueError("hydro needs an equation of state (Physics.eos)")
        if self.gravity_softening and self.dim != 3:
            raise ValueError(f"gravity needs dim=3 (got dim={self.dim})")
        if self.gravity_softening and self.gravity_solver not in GRAVITY_SOLVERS:
            raise ValueError(f"gravity_solver={self.gravity_solver!r}: allowed values are {', '.join(GRAVITY_SOLVERS)}")
        if self.courant_form not in COURANT_FORMS:
            raise ValueError(f"courant_form={self.courant_form!r}: allowed values are {', '.join(COURANT_FORMS)}")
        if self.courant is None:
            self.courant = COURANT_DEFAULTS[self.courant_form]
        if not 0.0 < self.courant <= 1.0:
            raise ValueError(f"courant={self.courant}: allowed range is (0, 1]")
        if not self.h_max > 0:
            raise ValueError(f"h_max={self.h_max}: must be positive")
        if self.fixed_temperature is not None:
            if not (self.fixed_temperature > 0 and math.isfinite(self.fixed_temperature)):
                raise ValueError(f"fixed_temperature={self.fixed_temperature}: allowed range is (0, inf) K")
            if self.fixed_energy:
                raise ValueError("fixed_temperature and fixed_energy: choose at most one")
            if not (self.hydro and hasattr(self.eos, "energy_at_temperature")):
                raise ValueError("fixed_temperature needs hydro with an EOS that has a temperature (Tillotson)")
        if self.timestep not in TIMESTEPS:
            raise ValueError(f"timestep={self.timestep!r}: allowed values are {', '.join(TIMESTEPS)}")
        if self.timestep_limiter not in LIMITER_FACTORS:
            raise ValueError(f"timestep_limiter={self.timestep_limiter!r}: allowed values are "
                             f"{', '.join(map(str, LIMITER_FACTORS))}")
        if self.timestep == "individual":
            if self.integrator != "leapfrog":
                raise ValueError(f"timestep=individual needs integrator=leapfrog (got {self.integrator}): "
                                 "the Runge-Kutta and predictor-corrector integrators take global steps")
            if not self.hydro:
                raise ValueError("timestep=individual needs hydro (a gravity-only run keeps global steps)")
        if not (isinstance(self.reorder_every, int) and self.reorder_every >= 0):
            raise ValueError(f"reorder_every={self.reorder_every!r}: allowed values are integers >= 0")
        if self.fixed_energy and not self.hydro:
            raise ValueError("fixed_energy needs hydro")
        self.box = tuple(float(b) for b in self.box) + (0.0,) * (3 - len(self.box))

    @property
    def holds_energy(self) -> bool:
        """A relaxation holds u (du/dt = 0): it is then not a state variable of the integrators."""
        return self.fixed_energy or self.fixed_temperature is not None

    def time_step_settings(self) -> dict:
        """The time-step rules the run used (resolved defaults), as reported in summary.json."""
        out = {"integrator": self.integrator, "timestep": self.timestep,
               "accel_factor": self.accel_factor,
               "dt_max": self.dt_max if math.isfinite(self.dt_max) else None, "dt_min": self.dt_min}
        if self.hydro:
            out.update(courant_form=self.courant_form, courant=self.courant)
        if self.timestep == "individual":
            out["timestep_limiter"] = self.timestep_limiter
        if self.integrator in ("rkf12", "rkf45", "auto"):
            out.update(rtol=self.rtol, atol=self.atol)
        return out

    def modules(self) -> list[str]:
        """The physics built, as reported in summary.json."""
        mods = []
        if self.hydro:
            mods += ["hydro", self.eos.name, self.kernel]
            if self.viscosity:
                mods.append("viscosity_balsara" if self.viscosity.balsara else "viscosity")
        if self.gravity_softening:
            mods += ["gravity", f"softening_{self.gravity_softening}"]
        if any(self.box[: self.dim]):
            mods.append("periodic")
        if self.damping:
            mods.append("damping")
        if self.fixed_temperature is not None:
            mods.append("fixed_temperature")
        if self.fixed_energy:
            mods.append("fixed_energy")
        mods.append(self.integrator)
        return mods
