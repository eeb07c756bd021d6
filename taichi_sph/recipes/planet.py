"""Differentiated planets as SPH bodies: build from a hydrostatic profile, settle, cache, load.

A :class:`Body` holds one body's particles in internal units. :func:`build_planet`
integrates the hydrostatic profile (:mod:`.planet_profile`, Tillotson EOS), places
equal-mass particles on near-equal-area shells and then settles them with damped
SPH + self-gravity (:func:`settle`) until the rms speed is below a fraction of the
escape speed. Settled bodies are cached (HDF5 snapshots) under
``~/.cache/taichi-sph/bodies`` so a sweep or a second run does not settle again.
:func:`load_body` reads a relaxed body from an earlier run's snapshot or a
WoMa/SWIFT initial-condition file.
"""
import hashlib
import json
import math
from dataclasses import dataclass, field, replace

import numpy as np

from .. import backend
from ..units import M_EARTH, PLANETARY

#: Body fields (internal units).
BODY_FIELDS = ("x", "v", "m", "h", "u", "mat")


@dataclass
class Body:
    x: np.ndarray
    v: np.ndarray
    m: np.ndarray
    h: np.ndarray
    u: np.ndarray
    mat: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.m)

    @property
    def mass(self) -> float:
        return float(self.m.sum())

    def centre_of_mass(self):
        return (self.m[:, None] * self.x).sum(0) / self.mass, (self.m[:, None] * self.v).sum(0) / self.mass

    def radius(self, fraction=0.995) -> float:
        """Radius enclosing ``fraction`` of the mass about the centre of mass."""
        c, _ = self.centre_of_mass()
        r = np.linalg.norm(self.x - c, axis=1)
        order = np.argsort(r)
        cm = np.cumsum(self.m[order])
        return float(r[order][np.searchsorted(cm, fraction * cm[-1])])

    def centred(self) -> "Body":
        """The body moved to rest at the origin."""
        c, vc = self.centre_of_mass()
        return replace(self, x=self.x - c, v=self.v - vc)

    def arrays(self, origin: int | None = None) -> dict:
        out = {k: getattr(self, k) for k in BODY_FIELDS}
        if origin is not None:
            out["origin"] = np.full(self.n, origin, dtype=np.int32)
        return out


def escape_speed(mass, radius, G) -> float:
    return math.sqrt(2.0 * G * mass / radius)


def planet_physics(materials, *, kernel="cubic_spline", low_density="tension", tables=None, damping=0.0,
                   units=PLANETARY, h_max=None, eta=None, viscosity=None, fixed_temperature=None, fixed_energy=False,
                   **integration):
    """Hydro (each material's EOS: Tillotson with ``low_density``, tables from the folder ``tables``
    or WoMa's) + self-gravity for planetary runs, softening matched to the kernel.

    ``damping``, ``fixed_temperature``, ``fixed_energy``: the relaxation switches of
    :class:`~taichi_sph.physics.Physics` (settling only).
    ``integration``: integrator, rtol, atol (see :func:`taichi_sph.params.integration`)."""
    from ..eos.mixture import planetary_eos
    from ..hydro import Viscosity
    from ..physics import Physics

    return Physics(dim=3, eos=planetary_eos(materials, low_density=low_density, tables=tables), kernel=kernel, eta=eta,
                   viscosity=viscosity or Viscosity(), gravity_softening="exponential" if kernel == "exponential" else "cubic_spline",
                   G=units.G, h_max=h_max or math.inf, damping=damping, fixed_temperature=fixed_temperature,
                   fixed_energy=fixed_energy, **integration)


def _eta(kernel):
    from ..kernels import kernel_class

    return kernel_class(kernel).default_eta


def build_planet(mass_earth, core_fraction, *, core_material="iron", mantle_material="granite",
                 temperature=None, specific_energy=None, n=2000, kernel="cubic_spline", seed=0,
                 tables=None, units=PLANETARY) -> Body:
    """Unsettled particles of a hydrostatic planet (``temperature`` K or ``specific_energy`` J/kg;
    ``tables``: the folder of EOS tables, default WoMa's)."""
    from ..ic.planet_profile import hydrostatic_profile, place_particles

    prof = hydrostatic_profile(mass_earth * M_EARTH, core_fraction, core_material, mantle_material,
                               temperature_K=temperature, specific_energy=specific_energy, tables=tables)
    parts = place_particles(prof, n, seed=seed)
    m = parts["mass"] / units.mass_kg
    rho = parts["rho"] / units.density
    meta = {"mass_earth": mass_earth, "core_fraction": core_fraction, "core_material": str(core_material),
            "mantle_material": str(mantle_material), "temperature_K": temperature,
            "specific_energy_J_kg": specific_energy, "n": n, "kernel": kernel, "tables": tables,
            "profile_radius": prof.radius / units.length_m, "core_radius": prof.core_radius / units.length_m,
            "profile": {"r": (prof.r / units.length_m).tolist(), "rho": (prof.rho / units.density).tolist()}}
    x = parts["pos"] / units.length_m
    return Body(x=x, v=np.zeros_like(x), m=m, h=_eta(kernel) * np.cbrt(m / rho), u=parts["u"] / units.specific_energy,
                mat=parts["material"].astype(np.int32), meta=meta)


def settle(body: Body, *, kernel="cubic_spline", tol=0.003, max_rounds=10, units=PLANETARY, progress=False) -> Body:
    """Damped relaxation (a -= v / t_ff) until the rms speed is below ``tol`` of the escape speed.

    The default tolerance (0.3%) leaves room for the free evolution afterwards to stay below 1%.

    Each round runs 3 free-fall times t_ff = sqrt(R^3 / (G M)); velocities are zeroed between rounds
    (one :class:`~taichi_sph.run.simulation.Simulation`, reset to each round's state).
    The profile's thermal state is held while the particles settle: an isothermal body keeps
    u = u_cold(rho) + C_V T at its own SPH density, a uniform-u body keeps its u (as SWIFT's
    fixed-entropy settling does). Left to the energy equation, the viscous and PdV work of
    settling heated a 2000 K Earth's centre to ~16,000 K (N = 1000), and the hotter core
    settled ~5% below the hydrostatic density.
    """
    from ..scene import Setup
    from ..run.simulation import Simulation

    G = units.G
    radius = body.meta.get("profile_radius") or body.radius()
    t_ff = math.sqrt(radius**3 / (G * body.mass))
    v_esc = escape_speed(body.mass, radius, G)
    T = body.meta.get("temperature_K")
    physics = planet_physics(sorted(set(body.mat.tolist())), kernel=kernel, damping=1.0 / t_ff, units=units,
                             tables=body.meta.get("tables"), fixed_temperature=T, fixed_energy=T is None)
    state = body.arrays()
    rms = math.inf
    sim = Simulation(Setup(physics=physics, particles=state, t_end=3 * t_ff, units=units, n_snapshots=1),
                     name="settle", progress=progress)
    for rounds in range(1, max_rounds + 1):
        if rounds > 1:
            sim.reset(state)  # the same run again from the new state: kernels and fields kept
        sim.run()
        p = sim.particles()
        rms = float(np.sqrt(np.sum(p["m"] * np.sum(p["v"] ** 2, 1)) / np.sum(p["m"])))
        state = {k: p[k] for k in BODY_FIELDS}
        state["v"] = np.zeros_like(state["v"])
        if rms < tol * v_esc:
            break
    meta = dict(body.meta, settled=True, settle_rounds=rounds, settle_rms_over_vesc=rms / v_esc,
                settle_time=rounds * 3 * t_ff)
    return replace(body, **{k: state[k] for k in BODY_FIELDS}, meta=meta)


def _cache_key(args: dict) -> str:
    return hashlib.sha1(json.dumps(args, sort_keys=True, default=str).encode()).hexdigest()[:16]


def settled_planet(mass_earth, core_fraction, *, n, kernel="cubic_spline", progress=False, **kw) -> Body:
    """A built and settled planet, from the cache when the same one was settled before."""
    from ..io.snapshot import write_snapshot

    args = dict(mass_earth=mass_earth, core_fraction=core_fraction, n=n, kernel=kernel,
                precision=backend.current().precision, version=5, **kw)
    path = backend.cache_dir() / "bodies" / f"planet_{_cache_key(args)}.hdf5"
    if path.exists():
        return load_body(path)
    body = settle(build_planet(mass_earth, core_fraction, n=n, kernel=kernel, **kw), kernel=kernel, progress=progress)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_snapshot(path, _swift_arrays(body), time=0.0, units=PLANETARY, dim=3, box_size=None,
                   parameters={"body": json.dumps({k: v for k, v in body.meta.items() if k != "profile"}, default=str),
                               "profile": json.dumps(body.meta.get("profile"))},
                   run_name="settled planet")
    return body


def _swift_arrays(body: Body) -> dict:
    n = body.n
    return {"Coordinates": body.x, "Velocities": body.v, "Masses": body.m, "SmoothingLengths": body.h,
            "InternalEnergies": body.u, "ParticleIDs": np.arange(n, dtype=np.int64),
            "Densities": body.m / (body.h / 1.2) ** 3, "Pressures": np.zeros(n), "MaterialIDs": body.mat}


def load_body(path, units=PLANETARY) -> Body:
    """A body from a snapshot of this code or a WoMa/SWIFT initial-condition file (any units)."""
    from ..io.snapshot import read_snapshot

    snap = read_snapshot(path, units=units)
    p = snap.particles
    for name in ("Coordinates", "Masses", "InternalEnergies", "MaterialIDs"):
        if name not in p:
            raise ValueError(f"{path}: dataset PartType0/{name} is missing; a body needs Coordinates, "
                             "Masses, InternalEnergies, MaterialIDs (and Velocities, SmoothingLengths)")
    from ..particles import check_particles

    raw = {"x": p["Coordinates"], "m": p["Masses"], "u": p["InternalEnergies"], "mat": p["MaterialIDs"]}
    for key, name in (("v", "Velocities"), ("h", "SmoothingLengths"), ("id", "ParticleIDs"), ("origin", "Origins")):
        if name in p:
            raw[key] = p[name]
    check_particles(raw, 3, where=str(path), names={"x": "PartType0/Coordinates", "m": "PartType0/Masses",
                    "u": "PartType0/InternalEnergies", "mat": "PartType0/MaterialIDs", "v": "PartType0/Velocities",
                    "h": "PartType0/SmoothingLengths", "id": "PartType0/ParticleIDs", "origin": "PartType0/Origins"})
    x = np.asarray(p["Coordinates"], dtype=float)
    m = np.asarray(p["Masses"], dtype=float)
    h = p.get("SmoothingLengths")
    if h is None:
        rho = p.get("Densities")
        h = 1.2 * np.cbrt(m / rho) if rho is not None else np.full(len(m), 0.1)
    meta = {}
    params = snap.parameters or {}
    for key in ("body", "profile"):
        if key in params:
            try:
                meta[key] = json.loads(params[key])
            except (TypeError, ValueError):
                pass
    meta = dict(meta.pop("body", {}), profile=meta.get("profile"), source=str(path))
    if "Origins" in p:
        meta["origins"] = np.asarray(p["Origins"], np.int32)
    return Body(x=x, v=np.asarray(p.get("Velocities", np.zeros_like(x)), dtype=float), m=m, h=np.asarray(h, float),
                u=np.asarray(p["InternalEnergies"], float), mat=np.asarray(p["MaterialIDs"], np.int32), meta=meta)
