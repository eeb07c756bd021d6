"""Post-impact classification of particles: planet, disk, escaping (Canup 2004 style).

The seed (Benz 1986) reports, for each giant-impact run, the
mass left in orbit (a disk, "more than 1.5 moon masses" for mass ratios 0.12-0.16),
the mass escaping "in form of high velocity jets", the iron content of the orbiting
material ("very small"), the share of the orbiting mass that comes from the impactor
("most (90%)") and a self-gravitating clump in orbit of "exactly a moon mass" for
M_imp/M_target = 0.14. This module measures those quantities from one snapshot
(positions, velocities, masses, material ids and origin flags), following the
iterative classification of Canup (2004, Icarus 168, 433; docs/physics.md section 9;
the details of her scheme are "unchecked" there and the choices below are ours):

1. *Initial planet.* The centre is the particle of minimum gravitational potential
   (the ``potential`` given, e.g. a run's own; else the least estimated potential
   among an evenly strided sample of at most 1024 particles: potential from all
   particles, or from an evenly strided subset of 16384 with its mass scaled up to
   the total, Plummer-softened with the median nearest-neighbour distance). The
   first planet is the set of particles within the radius ``r0`` that maximises
   ``M(<r)/r`` about that centre (the peak of the circular-velocity curve, which is
   exactly the surface of a uniform sphere); at least 32 particles are enclosed.
2. *Planet properties* from the current members: mass ``M_p``, centre-of-mass
   position and velocity, and radius ``R_p`` (see :func:`classify`, ``planet_density``).
3. *Orbits about the planet* (test-particle two-body orbits about a point mass
   ``M_p`` at the planet's centre of mass): specific energy ``E = v^2/2 - G M_p / r``
   and specific angular momentum ``h = |r x v|``.
   ``E >= 0`` -> escaping (label 2). Otherwise, with the default
   ``criterion="a_eq"`` (Canup 2004), the radius of the circular orbit of the same
   angular momentum ``a_eq = h^2 / (G M_p)`` is compared with ``R_p``: ``a_eq > R_p`` ->
   disk (label 1), else planet (label 0). ``criterion="periapsis"`` uses the
   periapsis ``q = a (1 - e) = a_eq / (1 + e)`` instead. Since ``a_eq >= q`` the
   periapsis rule puts more mass into the planet.
4. The planet members are the label-0 particles; repeat from 2 until the membership
   does not change (``converged``) or ``max_iter`` passes have run.

The disk mass includes any clump in orbit (Benz's "mass put into orbit" counts the
clump and the disk together); the largest self-bound clumps are reported separately
(friends-of-friends among the non-planet particles, then a total-energy check): the
largest on a bound orbit about the planet (``largest_clump_mass``) and the largest
whose centre of mass escapes (``largest_escaping_clump_mass``).

Everything works in any consistent internal units: pass ``G`` in those units.
:func:`impact_metrics` converts to lunar masses and L_EM with a
:class:`~taichi_sph.units.UnitSystem`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from taichi_sph.eos.materials import iron_ids
from taichi_sph.units import L_EM, M_EARTH, M_MOON, R_EARTH, UnitSystem

PLANET, DISK, ESCAPING = 0, 1, 2

#: Default material ids counted as iron (100 is SWIFT's Tillotson iron).
DEFAULT_IRON_IDS = iron_ids()
ENVELOPE_DENSITY = 0.1  # fraction of the planet's median density below which a member adds no volume

_POT_SAMPLE = 1024  # particles at which the potential is evaluated for the initial centre
_POT_SOURCES = 16384  # particles whose gravity enters that potential (mass rescaled)
_MIN_INITIAL = 32  # particles enclosed by the initial planet at least
_MAX_PAIR_BLOCK = 4_000_000  # pair distances held in memory at once


@dataclass
class ImpactResult:
    """Outcome of :func:`classify`, in the internal units of the input.

    ``labels``: int8 array, 0 planet, 1 disk (bound, orbit clear of the planet),
    2 escaping (specific orbital energy about the planet >= 0).
    Fractions are NaN where they are undefined (no disk, or no ``material`` /
    ``origin`` array given). ``bound_angular_momentum`` is ``|sum m (r - r_p) x (v - v_p)|``
    over planet + disk particles, about the planet's centre of mass ``r_p`` in its
    rest frame ``v_p``.
    """

    labels: np.ndarray
    planet_mass: float
    planet_radius: float
    planet_position: np.ndarray
    planet_velocity: np.ndarray
    disk_mass: float
    disk_iron_fraction: float
    disk_impactor_fraction: float
    escaping_mass: float
    bound_angular_momentum: float
    bound_angular_momentum_vector: np.ndarray
    largest_clump_mass: float  # the largest self-bound clump on a bound orbit about the planet
    largest_clump_n: int
    largest_escaping_clump_mass: float  # the largest self-bound clump whose centre of mass escapes
    largest_escaping_clump_n: int
    linking_length: float
    n_iter: int
    converged: bool
    criterion: str

    @property
    def n_planet(self) -> int:
        return int(np.count_nonzero(self.labels == PLANET))

    @property
    def n_disk(self) -> int:
        return int(np.count_nonzero(self.labels == DISK))

    @property
    def n_escaping(self) -> int:
        return int(np.count_nonzero(self.labels == ESCAPING))


# ----------------------------------------------------------------------------- input checks
def _as_vectors(name: str, a, n: int | None) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name} has {arr.shape[0]} rows but pos has {n}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains non-finite values")
    return arr


def _as_per_particle(name: str, a, n: int, dtype) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim != 1 or arr.shape[0] != n:
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if dtype is np.float64:
        arr = arr.astype(np.float64)
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} contains non-finite values")
    else:
        if not np.issubdtype(arr.dtype, np.integer):
            if not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
                raise ValueError(f"{name} must hold integers")
        arr = arr.astype(np.int64)
    return arr


def _positive(name: str, x) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {x!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a positive finite number, got {x!r}")
    return v


# ----------------------------------------------------------------------------- helpers
def _inverse_distance_sums(a, b, w, eps, skip_self=False) -> np.ndarray:
    """sum_j w_j / sqrt(|a_i - b_j|^2 + eps^2) at every a_i (``skip_self``: a is b, no j = i term),
    in row blocks of at most ``_MAX_PAIR_BLOCK`` pairs. The squared distances come from one matrix
    product, |a|^2 + |b|^2 - 2 a.b, with positions taken about b's mean (the cancellation is then
    ~1e-16 of the group's extent squared, far below eps^2)."""
    centre = np.mean(b, axis=0)
    a, b = np.asarray(a, np.float64) - centre, np.asarray(b, np.float64) - centre
    b2 = np.einsum("ij,ij->i", b, b)
    out = np.empty(a.shape[0])
    block = max(1, _MAX_PAIR_BLOCK // max(b.shape[0], 1))
    for s in range(0, a.shape[0], block):
        ab = a[s : s + block]
        r2 = np.einsum("ij,ij->i", ab, ab)[:, None] + b2[None, :] - 2.0 * (ab @ b.T)
        inv = 1.0 / np.sqrt(np.maximum(r2, 0.0) + eps * eps)
        if skip_self:
            rows = np.arange(ab.shape[0])
            inv[rows, rows + s] = 0.0
        out[s : s + block] = inv @ w
    return out


def _initial_planet(pos: np.ndarray, mass: np.ndarray, G: float, potential=None) -> np.ndarray:
    """Boolean mask of the first planet guess (see module docstring, step 1)."""
    n = pos.shape[0]
    if n <= _MIN_INITIAL:
        return np.ones(n, dtype=bool)
    centre = pos[int(np.argmin(potential))] if potential is not None else _potential_minimum(pos, mass, G)
    r = np.linalg.norm(pos - centre, axis=1)
    order = np.argsort(r, kind="stable")
    menc = np.cumsum(mass[order])
    rs = r[order]
    k0 = _MIN_INITIAL - 1
    with np.errstate(divide="ignore"):
        score = np.where(rs[k0:] > 0.0, menc[k0:] / rs[k0:], -np.inf)
    r0 = rs[k0 + int(np.argmax(score))]
    return r <= r0


def _potential_minimum(pos: np.ndarray, mass: np.ndarray, G: float) -> np.ndarray:
    """The sampled particle of least (estimated) potential (module docstring, step 1)."""
    n = pos.shape[0]
    tree = cKDTree(pos)
    dnn, _ = tree.query(pos, k=2)
    eps = float(np.median(dnn[:, 1]))
    if eps <= 0.0:
        eps = float(np.max(dnn[:, 1])) or 1.0
    sample = np.unique(np.linspace(0, n - 1, min(n, _POT_SAMPLE)).astype(np.int64))
    # sources: all particles, or an evenly strided subset with its mass scaled to the total
    src = np.unique(np.linspace(0, n - 1, min(n, _POT_SOURCES)).astype(np.int64))
    smass = mass[src] * (mass.sum() / mass[src].sum())
    sp = pos[sample]
    phi = -G * _inverse_distance_sums(sp, pos[src], smass, eps)
    return sp[int(np.argmin(phi))]


def _planet_radius(r: np.ndarray, m: np.ndarray, M: float, density, fraction: float, rho=None) -> float:
    """R_p from the bulk density (given), the members' own SPH volumes (``rho`` given), or the
    density inside the ``fraction`` mass radius; see :func:`classify`."""
    if density is not None:
        return (3.0 * M / (4.0 * math.pi * density)) ** (1.0 / 3.0)
    if rho is not None:
        condensed = rho >= ENVELOPE_DENSITY * np.median(rho)
        return float((3.0 / (4.0 * math.pi) * np.sum(m[condensed] / rho[condensed])) ** (1.0 / 3.0))
    order = np.argsort(r, kind="stable")
    cm = np.cumsum(m[order])
    i = int(np.searchsorted(cm, fraction * M * (1.0 - 1e-12)))
    r_f = r[order][min(i, r.size - 1)]
    # density rho_f = f M / (4/3 pi r_f^3) -> R_p = (3 M / (4 pi rho_f))^(1/3) = r_f f^(-1/3)
    return float(r_f) * fraction ** (-1.0 / 3.0)


def _orbits(pos, vel, mass, members, G, density, fraction, criterion, rho=None):
    M = float(mass[members].sum())
    xp = (mass[members, None] * pos[members]).sum(axis=0) / M
    vp = (mass[members, None] * vel[members]).sum(axis=0) / M
    dx = pos - xp
    dv = vel - vp
    r = np.linalg.norm(dx, axis=1)
    R = _planet_radius(r[members], mass[members], M, density, fraction, None if rho is None else rho[members])
    GM = G * M
    with np.errstate(divide="ignore", invalid="ignore"):
        energy = 0.5 * np.einsum("ij,ij->i", dv, dv) - GM / r
    hvec = np.cross(dx, dv)
    h2 = np.einsum("ij,ij->i", hvec, hvec)
    a_eq = h2 / GM
    if criterion == "a_eq":
        rmin = a_eq
    else:
        ecc = np.sqrt(np.maximum(0.0, 1.0 + 2.0 * energy * h2 / GM**2))
        rmin = a_eq / (1.0 + ecc)
    labels = np.full(pos.shape[0], PLANET, dtype=np.int8)
    at_centre = r == 0.0
    labels[(energy >= 0.0) & ~at_centre] = ESCAPING
    labels[(energy < 0.0) & (rmin > R) & ~at_centre] = DISK
    return labels, M, R, xp, vp


def _bound_energy(pos: np.ndarray, vel: np.ndarray, m: np.ndarray, G: float, eps: float) -> float:
    """Kinetic + Plummer-softened pairwise potential energy of a group in its own frame."""
    M = m.sum()
    vc = (m[:, None] * vel).sum(axis=0) / M
    kin = 0.5 * float((m * np.einsum("ij,ij->i", vel - vc, vel - vc)).sum())
    n = m.size
    scale = 1.0
    if n > 20000:  # estimate the potential energy from a fixed random subsample
        idx = np.random.default_rng(0).choice(n, 20000, replace=False)
        scale = (n * (n - 1)) / (20000 * 19999.0)
        pos, m = pos[idx], m[idx]
        n = 20000
    phi = _inverse_distance_sums(pos, pos, m, eps, skip_self=True)  # sum_j m_j / r_ij at every i
    pot = -0.5 * G * float(m @ phi)
    return kin + scale * pot


def _largest_clumps(pos, vel, mass, candidates, link, G, min_particles, check_bound, planet):
    """((mass, n) of the largest orbiting clump, (mass, n) of the largest escaping one): friends of
    friends among ``candidates``, self-bound (``check_bound``), sorted by whether the clump's centre
    of mass is bound to the planet ``(M_p, x_p, v_p)``."""
    idx = np.flatnonzero(candidates)
    none = (0.0, 0)
    if idx.size < max(min_particles, 1) or link <= 0.0:
        return none, none
    tree = cKDTree(pos[idx])
    pairs = tree.query_pairs(link, output_type="ndarray")
    n = idx.size
    graph = coo_matrix(
        (np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n)
    )
    ncomp, comp = connected_components(graph, directed=False)
    gmass = np.bincount(comp, weights=mass[idx], minlength=ncomp)
    gcount = np.bincount(comp, minlength=ncomp)
    M_p, x_p, v_p = planet
    found = {True: none, False: none}  # keyed by "bound to the planet"
    for g in np.argsort(-gmass, kind="stable"):
        if gcount[g] < min_particles or all(v != none for v in found.values()):
            continue
        members = idx[comp == g]
        if check_bound and _bound_energy(
            pos[members], vel[members], mass[members], G, 0.1 * link
        ) >= 0.0:
            continue
        w = mass[members] / gmass[g]
        r = np.linalg.norm((w[:, None] * pos[members]).sum(0) - x_p)
        v2 = float(np.sum(((w[:, None] * vel[members]).sum(0) - v_p) ** 2))
        orbiting = 0.5 * v2 - G * M_p / max(r, 1e-300) < 0.0
        if found[orbiting] == none:
            found[orbiting] = (float(gmass[g]), int(gcount[g]))
    return found[True], found[False]


# ----------------------------------------------------------------------------- public API
def _iterate_planet(pos, vel, mass, members, G, max_iter, rules):
    """Classify against the planet of ``members``, make the particles labelled planet the new members,
    and repeat until the membership stops changing (at most ``max_iter`` passes; ``rules`` are
    :func:`_orbits`' planet_density, radius_mass_fraction, criterion, density). Returns the last
    members, the last :func:`_orbits` result (computed with those members, unless the loop ended on
    ``max_iter`` or the planet vanished), the passes and whether it converged."""
    n_iter = 0
    while n_iter < max_iter:
        n_iter += 1
        orbits = _orbits(pos, vel, mass, members, G, *rules)
        new = orbits[0] == PLANET
        if np.array_equal(new, members):
            return members, orbits, n_iter, True
        if not mass[new].sum() > 0.0:  # the planet vanished: keep the last classification
            break
        members = new
    return members, orbits, n_iter, False


def classify(
    pos,
    vel,
    mass,
    *,
    G: float,
    material=None,
    origin=None,
    iron_ids=DEFAULT_IRON_IDS,
    max_iter: int = 50,
    planet_density: float | None = None,
    density=None,
    criterion: str = "a_eq",
    radius_mass_fraction: float = 0.9,
    link_factor: float = 1.5,
    linking_length: float | None = None,
    min_clump_particles: int = 5,
    check_clump_bound: bool = True,
    clumps: bool = True,
    potential=None,
) -> ImpactResult:
    """Split a post-impact snapshot into planet, disk and escaping particles (Canup 2004).

    Parameters (any consistent internal units, e.g. PLANETARY: M_earth, R_earth, hour):

    pos, vel : (N, 3) positions and velocities.
    mass : (N,) particle masses (>= 0, total > 0).
    G : Newton's constant in the same units (> 0).
    material : optional (N,) integer material ids; particles whose id is in ``iron_ids``
        count as iron for ``disk_iron_fraction`` (Benz 1986: the disk is iron-poor).
    origin : optional (N,) integer flags, 0 target, 1 impactor, for
        ``disk_impactor_fraction`` (Benz 1986: ~90% of the orbiting mass is impactor).
    max_iter : most classification passes (>= 1).
    planet_density : bulk density of the planet in internal units. If given,
        ``R_p = (3 M_p / (4 pi rho))^(1/3)`` as in Canup (2004). If None, the density is
        estimated from the planet members: with ``r_f`` the radius about the planet's
        centre of mass enclosing the fraction ``f = radius_mass_fraction`` of the
        members' mass, ``rho = f M_p / (4/3 pi r_f^3)`` and so ``R_p = r_f f^(-1/3)``
        (exact for a uniform sphere; a few per cent small for an Earth-like profile;
        insensitive to a few planet members far out on plunging orbits).
    density : optional (N,) SPH densities. With it (and no ``planet_density``) the
        planet's radius comes from its own density profile: the volume of the planet
        is the sum of its members' SPH volume elements m_i / rho_i (the particle volume
        of SPH, e.g. Hopkins 2013, MNRAS 428, 2840, sec. 2), R_p = (3 V / (4 pi))^(1/3),
        right for any layering (tested on a settled planet against its hydrostatic
        profile's radius). Members below ``ENVELOPE_DENSITY`` times the members' median
        density (vapour, the hot envelope of a post-impact planet) are left out of V:
        their volumes are large and ill-defined (after the default benz1986 impact, 1.7%
        of the members, whose volumes would raise R_p from 1.20 to 1.65 R_E).
    criterion : "a_eq" (default, Canup 2004: disk if ``a_eq = h^2/(G M_p) > R_p``) or
        "periapsis" (disk if ``q = a (1 - e) > R_p``).
    link_factor, linking_length : friends-of-friends linking length for clumps, either
        given directly (internal length units) or ``link_factor`` times the planet's mean
        interparticle spacing ``(4/3 pi R_p^3 / N_p)^(1/3)``. The default 1.5 links
        condensed matter down to roughly a third of the planet's mean density.
    min_clump_particles : smallest FoF group counted as a clump.
    check_clump_bound : keep only groups whose kinetic + mutual (Plummer-softened,
        softening 0.1 linking length) potential energy in their own frame is negative.
    clumps : False skips the clump search (the clump fields are then 0), e.g. for a second
        criterion's disk on the same snapshot.
    potential : optional (N,) gravitational potential per unit mass (a run's own direct
        sum); with it the initial centre (step 1) is the particle of least potential among
        all, instead of the sampled estimate.

    Returns an :class:`ImpactResult`. Clumps are searched among the non-planet
    (disk + escaping) particles; the disk mass includes clumps in orbit.
    Raises ValueError naming the offending argument for bad input.
    """
    pos = _as_vectors("pos", pos, None)
    n = pos.shape[0]
    if n == 0:
        raise ValueError("pos must hold at least one particle")
    vel = _as_vectors("vel", vel, n)
    mass = _as_per_particle("mass", mass, n, np.float64)
    rho = None if density is None else _as_per_particle("density", density, n, np.float64)
    if rho is not None and not np.all(rho > 0):
        raise ValueError("density must be > 0 for every particle")
    if np.any(mass < 0.0) or not mass.sum() > 0.0:
        raise ValueError("mass must be non-negative with a positive total")
    G = _positive("G", G)
    if material is not None:
        material = _as_per_particle("material", material, n, np.int64)
    if origin is not None:
        origin = _as_per_particle("origin", origin, n, np.int64)
    iron_ids = np.asarray(iron_ids, dtype=np.int64).ravel()
    if not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    if planet_density is not None:
        planet_density = _positive("planet_density", planet_density)
    if criterion not in ("a_eq", "periapsis"):
        raise ValueError(f"criterion must be 'a_eq' or 'periapsis', got {criterion!r}")
    radius_mass_fraction = _positive("radius_mass_fraction", radius_mass_fraction)
    if radius_mass_fraction > 1.0:
        raise ValueError(f"radius_mass_fraction must be in (0, 1], got {radius_mass_fraction}")
    link_factor = _positive("link_factor", link_factor)
    if linking_length is not None:
        linking_length = _positive("linking_length", linking_length)

    if potential is not None:
        potential = _as_per_particle("potential", potential, n, np.float64)
    members = _initial_planet(pos, mass, G, potential)
    if not mass[members].sum() > 0.0:
        members = mass > 0.0
    members, (labels, M, R, xp, vp), n_iter, converged = _iterate_planet(
        pos, vel, mass, members, G, max_iter, (planet_density, radius_mass_fraction, criterion, rho))

    disk = labels == DISK
    esc = labels == ESCAPING
    bound = ~esc
    disk_mass = float(mass[disk].sum())
    nan = float("nan")
    if disk_mass > 0.0 and material is not None:
        iron_frac = float(mass[disk & np.isin(material, iron_ids)].sum()) / disk_mass
    else:
        iron_frac = nan
    if disk_mass > 0.0 and origin is not None:
        imp_frac = float(mass[disk & (origin == 1)].sum()) / disk_mass
    else:
        imp_frac = nan
    Lvec = (mass[bound, None] * np.cross(pos[bound] - xp, vel[bound] - vp)).sum(axis=0)

    n_p = max(int(np.count_nonzero(members)), 1)
    if linking_length is None:
        spacing = (4.0 / 3.0 * math.pi * R**3 / n_p) ** (1.0 / 3.0)
        linking_length = link_factor * spacing
    (clump_mass, clump_n), (esc_mass, esc_n) = _largest_clumps(
        pos, vel, mass, (labels != PLANET) & clumps, linking_length, G,
        max(int(min_clump_particles), 1), check_clump_bound, (M, xp, vp),
    )
    return ImpactResult(
        labels=labels,
        planet_mass=M,
        planet_radius=float(R),
        planet_position=xp,
        planet_velocity=vp,
        disk_mass=disk_mass,
        disk_iron_fraction=iron_frac,
        disk_impactor_fraction=imp_frac,
        escaping_mass=float(mass[esc].sum()),
        bound_angular_momentum=float(np.linalg.norm(Lvec)),
        bound_angular_momentum_vector=Lvec,
        largest_clump_mass=clump_mass,
        largest_clump_n=clump_n,
        largest_escaping_clump_mass=esc_mass,
        largest_escaping_clump_n=esc_n,
        linking_length=float(linking_length),
        n_iter=n_iter,
        converged=converged,
        criterion=criterion,
    )


def impact_metrics(result: ImpactResult, units: UnitSystem) -> dict:
    """Summary of an :class:`ImpactResult` in physical units (the seed's outcome metrics).

    Masses in lunar masses (M_MOON = 7.342e22 kg) except ``planet_mass_earth``
    (M_EARTH), ``planet_radius_earth`` in R_EARTH, angular momentum in
    L_EM = 3.5e34 kg m^2/s (docs/physics.md section 9). Fractions are mass fractions of the
    disk; they are None where undefined (no disk, or no material/origin data).
    Benz (1986) reports >1.5 lunar masses in orbit for mass ratios 0.12-0.16, an
    iron-poor disk, ~90% impactor material in orbit and a ~1 lunar-mass clump.
    """
    if not isinstance(result, ImpactResult):
        raise ValueError("result must be an ImpactResult")
    if not isinstance(units, UnitSystem):
        raise ValueError("units must be a UnitSystem")
    to_lunar = units.mass_kg / M_MOON

    def frac(x: float):
        return None if not math.isfinite(x) else float(x)

    return {
        "disk_mass_lunar": result.disk_mass * to_lunar,
        "disk_iron_fraction": frac(result.disk_iron_fraction),
        "disk_impactor_fraction": frac(result.disk_impactor_fraction),
        "escaping_mass_lunar": result.escaping_mass * to_lunar,
        "angular_momentum_LEM": result.bound_angular_momentum * units.angular_momentum / L_EM,
        "largest_clump_mass_lunar": result.largest_clump_mass * to_lunar,
        "largest_escaping_clump_mass_lunar": result.largest_escaping_clump_mass * to_lunar,
        "planet_mass_earth": result.planet_mass * units.mass_kg / M_EARTH,
        "planet_radius_earth": result.planet_radius * units.length_m / R_EARTH,
        "n_disk": result.n_disk,
        "n_escaping": result.n_escaping,
    }


def disk_vapour_fraction(labels, mass, material, rho, u, tables: str | None = None) -> dict:
    """Vapour mass fraction of the disk (label 1), SI ``rho`` (kg/m^3) and ``u`` (J/kg).

    Each disk particle of a tabulated material whose table carries a liquid-vapour dome
    contributes its vapour fraction by the entropy lever rule (Nakajima & Stevenson 2014;
    :mod:`taichi_sph.eos.tabulated`); others (Tillotson, tables without a dome) have no
    phase and are left out.  Returns ``disk_vapour_fraction`` (mass-weighted over the
    particles that have one; NaN if none) and ``disk_vapour_coverage`` (their share of the
    disk's mass).
    """
    from taichi_sph.eos import TableMaterial, host_table, vapour_fraction
    from taichi_sph.eos.materials import BY_ID

    labels, mass, material = np.asarray(labels), np.asarray(mass, float), np.asarray(material)
    disk = labels == 1
    disk_mass = float(mass[disk].sum())
    vapour = covered = 0.0
    for mat_id in np.unique(material[disk]):
        m = BY_ID.get(int(mat_id))
        if not isinstance(m, TableMaterial) or host_table(m, tables).tables[0].dome is None:
            continue
        sel = disk & (material == mat_id)
        x = vapour_fraction(m.mat_id, np.asarray(rho)[sel], np.asarray(u)[sel], tables=tables)
        vapour += float(np.sum(mass[sel] * x))
        covered += float(mass[sel].sum())
    return {"disk_vapour_fraction": vapour / covered if covered > 0 else math.nan,
            "disk_vapour_coverage": covered / disk_mass if disk_mass > 0 else math.nan}
