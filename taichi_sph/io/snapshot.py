"""HDF5 snapshots in the layout of SWIFT's planetary runs.

The reference is SWIFT (swift.strw.leidenuniv.nl, ``src/common_io.c`` and
``src/single_io.c``): gas particles in ``PartType0`` with SWIFT's dataset
names, every dataset carrying SWIFT's unit attributes (base-unit exponents,
cgs conversion factor, description), and the groups ``Header``, ``Units``,
``InternalCodeUnits``, ``Cosmology``, ``Parameters`` and ``Code``. Files
written here can be read by SWIFT's planetary scripts, WoMa and
swiftsimio-like readers; ``read_snapshot`` also reads SWIFT and WoMa files.

Choices where SWIFT has no direct equivalent (documented, not SWIFT's):

* The run is not cosmological: ``a-scale exponent`` is 0 for every field and
  values are stored as physical (``Value stored as physical`` = 1).
* ``Header/BoxSize`` is the periodic box; for a non-periodic run it is
  ``[0, 0, 0]``. SWIFT's planetary scripts centre positions on ``BoxSize/2``,
  so a zero box leaves origin-centred coordinates where they are. The extra
  attribute ``Header/Periodic`` (1 or 0) says which case applies.
* ``NumPart_*``, ``MassTable`` and ``Flag_Entropy_ICs`` have 6 entries
  (GADGET/SWIFT particle types, gas in slot 0).
* In ``Parameters`` nested dicts are flattened to ``Section:name`` as SWIFT
  does; numbers are stored as numbers, booleans as 0/1, numeric lists as
  arrays and everything else as strings. ``read_snapshot`` nests them again.
"""
from __future__ import annotations

import math
import os
import re
import time as _time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from taichi_sph.units import DIMENSIONLESS, PLANETARY, UnitSystem

from .atomic import atomic_path

__all__ = [
    "FIELDS",
    "Snapshot",
    "list_snapshots",
    "read_snapshot",
    "snapshot_path",
    "write_snapshot",
]

#: Exponents of (mass, length, time, current, temperature) and a description, per SWIFT dataset name.
FIELDS: dict[str, tuple[tuple[float, float, float, float, float], str]] = {
    "Coordinates": ((0, 1, 0, 0, 0), "Positions of the particles"),
    "Velocities": ((0, 1, -1, 0, 0), "Velocities of the particles"),
    "Accelerations": ((0, 1, -2, 0, 0), "Accelerations of the particles"),
    "Masses": ((1, 0, 0, 0, 0), "Masses of the particles"),
    "SmoothingLengths": ((0, 1, 0, 0, 0), "Smoothing lengths of the particles"),
    "InternalEnergies": ((0, 2, -2, 0, 0), "Specific internal energies of the particles"),
    "ParticleIDs": ((0, 0, 0, 0, 0), "Unique IDs of the particles"),
    "Densities": ((1, -3, 0, 0, 0), "Densities of the particles"),
    "Pressures": ((1, -1, -2, 0, 0), "Pressures of the particles"),
    "MaterialIDs": ((0, 0, 0, 0, 0), "Material IDs of the particles"),
    "Potentials": ((0, 2, -2, 0, 0), "Gravitational potentials of the particles"),
    "Temperatures": ((0, 0, 0, 0, 1), "Temperatures of the particles"),
    "Entropies": ((0, 2, -2, 0, -1), "Specific entropies of the particles"),
    "Origins": ((0, 0, 0, 0, 0), "Origin tags of the particles (e.g. target or impactor body)"),
}

REQUIRED = (
    "Coordinates",
    "Velocities",
    "Masses",
    "SmoothingLengths",
    "InternalEnergies",
    "ParticleIDs",
    "Densities",
    "Pressures",
)
#: Fields stored with 3 columns whatever the dimension (SWIFT pads 1D/2D runs with zeros).
VECTOR_FIELDS = ("Coordinates", "Velocities", "Accelerations")
#: Singular names (WoMa, older SWIFT) -> SWIFT's plural names.
ALIASES = {
    "SmoothingLength": "SmoothingLengths",
    "InternalEnergy": "InternalEnergies",
    "Density": "Densities",
    "Pressure": "Pressures",
    "MaterialID": "MaterialIDs",
    "ParticleID": "ParticleIDs",
    "Potential": "Potentials",
    "Temperature": "Temperatures",
    "Entropy": "Entropies",
    "Mass": "Masses",
    "Velocity": "Velocities",
}
_INT_DTYPES = {"ParticleIDs": np.int64, "MaterialIDs": np.int32}

_NTYPES = 6
_UNIT_KEYS = (
    "Unit mass in cgs (U_M)",
    "Unit length in cgs (U_L)",
    "Unit time in cgs (U_t)",
    "Unit current in cgs (U_I)",
    "Unit temperature in cgs (U_T)",
)
_EXP_KEYS = ("U_M exponent", "U_L exponent", "U_t exponent", "U_I exponent", "U_T exponent")
_CGS_KEY = "Conversion factor to CGS (not including cosmological corrections)"
_PHYS_CGS_KEY = "Conversion factor to physical CGS (including cosmological corrections)"
_SNAPSHOT_RE = re.compile(r"^snapshot_(\d+)\.hdf5$")
_CODE_KEYS = {"version": "Code Version", "git_revision": "Git Revision", "git_branch": "Git Branch", "git_date": "Git Date"}


@dataclass
class Snapshot:
    """Contents of one snapshot; ``particles`` holds every ``PartType0`` dataset under SWIFT's names."""

    particles: dict[str, np.ndarray]
    time: float
    dim: int
    box_size: np.ndarray | None  # (dim,) periodic box, None for a non-periodic run
    units: UnitSystem
    parameters: dict
    header: dict
    code: dict = field(default_factory=dict)

#: Internal field name -> SWIFT snapshot dataset name.
SNAPSHOT_NAMES = {
    "x": "Coordinates",
    "v": "Velocities",
    "m": "Masses",
    "h": "SmoothingLengths",
    "u": "InternalEnergies",
    "id": "ParticleIDs",
    "rho": "Densities",
    "P": "Pressures",
    "mat": "MaterialIDs",
    "pot": "Potentials",
    "origin": "Origins",
}



def snapshot_path(out_dir: str | os.PathLike, index: int) -> Path:
    """``out_dir/snapshot_NNNN.hdf5`` (SWIFT's default basename and numbering)."""
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or index < 0:
        raise ValueError(f"snapshot index must be a non-negative integer, got {index!r}")
    return Path(out_dir) / f"snapshot_{int(index):04d}.hdf5"


def list_snapshots(out_dir: str | os.PathLike) -> list[Path]:
    """Snapshot files ``snapshot_NNNN.hdf5`` in ``out_dir``, sorted by index (temporaries excluded)."""
    d = Path(out_dir)
    if not d.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in d.iterdir() if (m := _SNAPSHOT_RE.match(p.name)) and p.is_file()]
    return [p for _, p in sorted(found)]


# ----------------------------------------------------------------------------- helpers


def _bytes(s: object) -> np.bytes_:
    """Fixed-length string attribute, as SWIFT writes them (readers call ``.decode``)."""
    return np.bytes_(str(s).encode("utf-8"))


def _cgs_base(units: UnitSystem) -> np.ndarray:
    c = units.cgs()
    return np.array([c[k] for k in _UNIT_KEYS], dtype=np.float64)


def _factor(base: np.ndarray, exps: Sequence[float]) -> float:
    return float(np.prod(base ** np.asarray(exps, dtype=np.float64)))


def _cgs_expression(exps: Sequence[float]) -> str:
    """SWIFT's ``Expression for physical CGS units`` string (units_general_cgs_conversion_string)."""
    if all(e == 0 for e in exps):
        return "[ - ] "

    def term(sym: str, e: float) -> str:
        if e == 1:
            return f"{sym} "
        if float(e).is_integer():
            return f"{sym}^{int(e)} "
        return f"{sym}^{e:7.4f} "

    internal = ("U_M", "U_L", "U_t", "U_I", "U_T")
    cgs = ("g", "cm", "s", "A", "K")
    out = " " + "".join(term(s, e) for s, e in zip(internal, exps) if e != 0)
    out += " [ " + "".join(term(s, e) for s, e in zip(cgs, exps) if e != 0) + "]"
    return out


def _normalise_names(particles: Mapping[str, object], where: str) -> dict[str, object]:
    out: dict[str, object] = {}
    for name, value in particles.items():
        if not isinstance(name, str) or not name or "/" in name:
            raise ValueError(f"{where}: invalid dataset name {name!r}")
        plural = ALIASES.get(name, name)
        if plural in out:
            raise ValueError(f"{where}: dataset {plural!r} given twice (as {name!r} too)")
        out[plural] = value
    return out


def _box_attr(box_size, dim: int) -> tuple[np.ndarray, int]:
    if box_size is None:
        return np.zeros(3), 0
    b = np.atleast_1d(np.asarray(box_size, dtype=np.float64))
    if b.ndim != 1 or b.size not in (1, dim, 3) or not np.all(np.isfinite(b)) or np.any(b <= 0):
        raise ValueError(f"box_size must be a positive number or {dim} or 3 positive numbers, got {box_size!r}")
    if b.size == 1:
        b = np.repeat(b, 3)  # SWIFT reads a scalar BoxSize as a cube
    elif b.size < 3:
        b = np.concatenate([b, np.full(3 - b.size, b.max())])
    return b, 1


def _flatten(params: Mapping, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for k, v in params.items():
        if not isinstance(k, str) or not k:
            raise ValueError(f"parameter names must be non-empty strings, got {k!r}")
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + ":"))
        else:
            out[key] = v
    return out


def _param_attr(v: object):
    if isinstance(v, (bool, np.bool_)):
        return np.int32(int(v))
    if isinstance(v, (int, np.integer)):
        return np.int64(v)
    if isinstance(v, (float, np.floating)):
        return np.float64(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        a = np.asarray(v)
        if a.size and a.dtype.kind in "iuf":
            return a
    return _bytes(v)


def _from_attr(v: object):
    if isinstance(v, bytes):
        return v.decode("utf-8", errors="replace")
    if isinstance(v, np.ndarray):
        if v.dtype.kind == "S":
            return [x.decode("utf-8", errors="replace") for x in v.tolist()]
        if v.dtype.kind == "O":
            return [x.decode("utf-8", errors="replace") if isinstance(x, bytes) else x for x in v.tolist()]
        return v
    if isinstance(v, np.generic):
        return v.item()
    return v


def _nest(flat: Mapping[str, object]) -> dict:
    out: dict = {}
    for key, value in flat.items():
        parts = key.split(":")
        node = out
        ok = True
        for p in parts[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                ok = False
                break
            node = nxt
        if ok and not (parts[-1] in node and isinstance(node[parts[-1]], dict)):
            node[parts[-1]] = value
        else:
            out[key] = value  # name clash: keep the flat key
    return out


def _prepare(particles: Mapping[str, np.ndarray], dim: int) -> dict[str, np.ndarray]:
    """Validate shapes, pad vectors to 3 columns, fix integer dtypes. ValueError names the dataset."""
    parts = _normalise_names(particles, "write_snapshot")
    for name in REQUIRED:
        if name not in parts:
            raise ValueError(f"write_snapshot: missing required dataset {name!r}")
    coords = np.asarray(parts["Coordinates"])
    if coords.ndim == 1 and dim == 1:
        coords = coords[:, None]
    if coords.ndim != 2:
        raise ValueError(f"write_snapshot: 'Coordinates' must have shape (N, {dim}) or (N, 3), got {coords.shape}")
    n = coords.shape[0]
    out: dict[str, np.ndarray] = {}
    for name, value in parts.items():
        a = coords if name == "Coordinates" else np.asarray(value)
        if name in VECTOR_FIELDS:
            if a.ndim == 1 and dim == 1:
                a = a[:, None]
            if a.ndim != 2 or a.shape[0] != n or a.shape[1] not in (dim, 3):
                raise ValueError(f"write_snapshot: {name!r} must have shape ({n}, {dim}) or ({n}, 3), got {a.shape}")
            if a.shape[1] < 3:
                a = np.concatenate([a, np.zeros((n, 3 - a.shape[1]), dtype=a.dtype)], axis=1)
        elif name in FIELDS:
            if a.shape != (n,):
                raise ValueError(f"write_snapshot: {name!r} must have shape ({n},), got {a.shape}")
        elif a.ndim == 0 or a.shape[0] != n:
            raise ValueError(f"write_snapshot: {name!r} must have {n} rows (one per particle), got shape {a.shape}")
        if name in _INT_DTYPES:
            if a.dtype.kind not in "iu":
                raise ValueError(f"write_snapshot: {name!r} must be integers, got dtype {a.dtype}")
            a = a.astype(_INT_DTYPES[name], copy=False)
        out[name] = a
    # SWIFT's order first (required, then the other known fields), then extras as given
    order = [k for k in REQUIRED] + [k for k in FIELDS if k in out and k not in REQUIRED]
    order += [k for k in out if k not in order]
    return {k: out[k] for k in order}


def _write_dataset(grp: h5py.Group, name: str, data: np.ndarray, base: np.ndarray, exps, description: str) -> None:
    d = grp.create_dataset(name, data=data)
    for key, e in zip(_EXP_KEYS, exps):
        d.attrs[key] = np.array([e], dtype=np.float32)
    d.attrs["h-scale exponent"] = np.array([0.0], dtype=np.float32)
    d.attrs["a-scale exponent"] = np.array([0.0], dtype=np.float32)
    d.attrs["Expression for physical CGS units"] = _bytes(_cgs_expression(exps))
    d.attrs["Lossy compression filter"] = _bytes("None")
    factor = _factor(base, exps)
    d.attrs[_CGS_KEY] = np.array([factor], dtype=np.float64)
    d.attrs[_PHYS_CGS_KEY] = np.array([factor], dtype=np.float64)
    d.attrs["Value stored as physical"] = np.array([1], dtype=np.int32)
    d.attrs["Property can be converted to comoving"] = np.array([0], dtype=np.int32)
    d.attrs["Description"] = _bytes(description)


# ----------------------------------------------------------------------------- writing


def write_snapshot(
    path: str | os.PathLike,
    particles: Mapping[str, np.ndarray],
    *,
    time: float,
    units: UnitSystem,
    dim: int,
    box_size: float | Sequence[float] | None,
    parameters: Mapping,
    run_name: str,
    code: Mapping[str, object] | None = None,
    field_units: Mapping[str, tuple[Sequence[float], str]] | None = None,
) -> Path:
    """Write a SWIFT-layout snapshot atomically and return its path.

    ``particles`` maps SWIFT dataset names to arrays in internal ``units``
    (required: Coordinates, Velocities, Masses, SmoothingLengths,
    InternalEnergies, ParticleIDs, Densities, Pressures; singular WoMa names
    are accepted). Vectors may have ``dim`` or 3 columns and are stored with 3.
    Extra arrays are stored too; they are dimensionless unless ``field_units``
    gives ``name -> ((M, L, t, I, T) exponents, description)``. ``code`` adds
    attributes to the ``Code`` group (``version``/``git_revision``/``git_branch``
    map to SWIFT's ``Code Version``/``Git Revision``/``Git Branch``).

    The file is written under a temporary name in the same directory, fsynced
    and renamed over ``path``: a reader sees the old file or the complete new
    one, never a partial one. On error the temporary is removed.
    """
    path = Path(path)
    if dim not in (1, 2, 3) or isinstance(dim, bool):
        raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")
    if not isinstance(units, UnitSystem):
        raise ValueError(f"units must be a UnitSystem, got {type(units).__name__}")
    t = float(time)
    if not math.isfinite(t):
        raise ValueError(f"time must be finite, got {time!r}")
    data = _prepare(particles, dim)
    box, periodic = _box_attr(box_size, dim)
    flat_params = _flatten(parameters or {})
    extra_units = dict(field_units or {})
    for name, spec in extra_units.items():
        try:
            exps, desc = spec
            exps = tuple(float(e) for e in exps)
            assert len(exps) == 5
        except Exception:
            raise ValueError(f"field_units[{name!r}] must be ((M, L, t, I, T) exponents, description)") from None
        extra_units[name] = (exps, str(desc))

    n = len(data["Coordinates"])
    base = _cgs_base(units)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "x") as f:
            _write_header(f, n=n, time=t, dim=dim, box=box, periodic=periodic, run_name=run_name)
            for group in ("Units", "InternalCodeUnits"):
                g = f.create_group(group)
                for key, value in units.cgs().items():
                    g.attrs[key] = np.array([value], dtype=np.float64)
            cosmo = f.create_group("Cosmology")
            cosmo.attrs["Cosmological run"] = np.array([0], dtype=np.int32)
            cosmo.attrs["Scale-factor"] = np.array([1.0])
            cosmo.attrs["Redshift"] = np.array([0.0])
            pg = f.create_group("Parameters")
            for key, value in flat_params.items():
                pg.attrs[key] = _param_attr(value)
            _write_code(f, code)
            grp = f.create_group("PartType0")
            for name, array in data.items():
                if name in extra_units:
                    exps, desc = extra_units[name]
                elif name in FIELDS:
                    exps, desc = FIELDS[name]
                else:
                    exps, desc = (0, 0, 0, 0, 0), "Extra field written by taichi-sph (no unit information)"
                _write_dataset(grp, name, array, base, exps, desc)
    return path


def _write_header(f: h5py.File, *, n: int, time: float, dim: int, box: np.ndarray, periodic: int, run_name: str) -> None:
    h = f.create_group("Header")
    counts = np.zeros(_NTYPES, dtype=np.int64)
    counts[0] = n
    h.attrs["BoxSize"] = box.astype(np.float64)
    h.attrs["Periodic"] = np.array([periodic], dtype=np.int32)
    h.attrs["Time"] = np.array([time], dtype=np.float64)
    h.attrs["Dimension"] = np.array([dim], dtype=np.int32)
    h.attrs["Redshift"] = np.array([0.0])
    h.attrs["Scale-factor"] = np.array([1.0])
    h.attrs["Code"] = _bytes("taichi-sph")
    h.attrs["RunName"] = _bytes(run_name)
    h.attrs["Snapshot date"] = _bytes(_time.ctime() + "\n")
    h.attrs["NumPart_ThisFile"] = counts
    h.attrs["NumPart_Total"] = (counts & 0xFFFFFFFF).astype(np.uint32)
    h.attrs["NumPart_Total_HighWord"] = (counts >> 32).astype(np.uint32)
    h.attrs["MassTable"] = np.zeros(_NTYPES, dtype=np.float64)
    h.attrs["Flag_Entropy_ICs"] = np.zeros(_NTYPES, dtype=np.uint32)
    h.attrs["NumFilesPerSnapshot"] = np.array([1], dtype=np.int32)
    h.attrs["ThisFile"] = np.array([0], dtype=np.int32)


def _write_code(f: h5py.File, code: Mapping[str, object] | None) -> None:
    attrs = {"Code": "taichi-sph", "Code Version": "unknown", "Git Revision": "unknown", "Git Branch": "unknown", "Git Date": "unknown"}
    for k, v in (code or {}).items():
        key = _CODE_KEYS.get(k, k)
        if key == "Code":
            continue  # always taichi-sph
        attrs[key] = v
    g = f.create_group("Code")
    for k, v in attrs.items():
        g.attrs[k] = _bytes("unknown" if v is None else v)


# ----------------------------------------------------------------------------- reading


def _known_system(length_m: float, mass_kg: float, time_s: float) -> UnitSystem:
    for u in (PLANETARY, DIMENSIONLESS):
        if np.allclose([u.length_m, u.mass_kg, u.time_s], [length_m, mass_kg, time_s], rtol=1e-12, atol=0):
            return u
    return UnitSystem(f"file (U_L={length_m:g} m, U_M={mass_kg:g} kg, U_t={time_s:g} s)", length_m, mass_kg, time_s)


def _dataset_exponents(d: h5py.Dataset, name: str):
    if all(k in d.attrs for k in _EXP_KEYS):
        return tuple(float(np.ravel(d.attrs[k])[0]) for k in _EXP_KEYS)
    if name in FIELDS:
        return FIELDS[name][0]
    return (0.0, 0.0, 0.0, 0.0, 0.0)


def read_snapshot(path: str | os.PathLike, units: UnitSystem | None = None) -> Snapshot:
    """Read a SWIFT-layout snapshot (ours, SWIFT's or WoMa's ICs).

    Every ``PartType0`` dataset is returned, singular names (WoMa) renamed to
    SWIFT's plural ones, 3-column vectors trimmed to ``Header/Dimension``.
    Without ``units`` values stay in the file's units (``Snapshot.units`` is
    built from the ``Units`` group); with ``units`` every dataset, the time and
    the box are converted using each dataset's base-unit exponents (or the
    known SWIFT field units where a file lacks them). Requires ``Units`` and
    ``PartType0/Coordinates``.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise ValueError(f"{path}: not a readable HDF5 file ({exc})") from None
    with f:
        if "PartType0" not in f:
            raise ValueError(f"{path}: no 'PartType0' group")
        if "Units" not in f:
            raise ValueError(f"{path}: no 'Units' group")
        ua = f["Units"].attrs
        try:
            file_cgs = np.array([float(np.ravel(ua[k])[0]) for k in _UNIT_KEYS[:3]] + [
                float(np.ravel(ua[k])[0]) if k in ua else 1.0 for k in _UNIT_KEYS[3:]
            ])
        except KeyError as exc:
            raise ValueError(f"{path}: 'Units' lacks {exc.args[0]!r}") from None
        header = {k: _from_attr(v) for k, v in f["Header"].attrs.items()} if "Header" in f else {}
        flat = {k: _from_attr(v) for k, v in f["Parameters"].attrs.items()} if "Parameters" in f else {}
        code = {k: _from_attr(v) for k, v in f["Code"].attrs.items()} if "Code" in f else {}
        periodic_flag = None
        if "Periodic" in header:
            periodic_flag = int(np.ravel(header["Periodic"])[0])
        elif "RuntimePars" in f and "PeriodicBoundariesOn" in f["RuntimePars"].attrs:
            periodic_flag = int(np.ravel(f["RuntimePars"].attrs["PeriodicBoundariesOn"])[0])

        file_units = _known_system(file_cgs[1] / 1e2, file_cgs[0] / 1e3, file_cgs[2])
        target = units if units is not None else file_units
        target_cgs = _cgs_base(target)  # U_I = U_T = 1 always

        raw: dict[str, tuple[np.ndarray, tuple]] = {}
        for name, d in f["PartType0"].items():
            if not isinstance(d, h5py.Dataset):
                continue
            plural = ALIASES.get(name, name)
            if plural in raw and plural != name:
                continue  # the plural name wins
            raw[plural] = (d[()], _dataset_exponents(d, plural))
    if "Coordinates" not in raw:
        raise ValueError(f"{path}: missing dataset 'PartType0/Coordinates'")

    if "Dimension" in header:
        dim = int(np.ravel(header["Dimension"])[0])
    else:
        shape = np.shape(raw["Coordinates"][0])
        dim = shape[1] if len(shape) == 2 else 1
    if dim not in (1, 2, 3):
        raise ValueError(f"{path}: unsupported Header/Dimension {dim}")

    def convert(a, exps):
        ratio = _factor(file_cgs, exps) / _factor(target_cgs, exps)
        if ratio == 1.0:
            return a
        return a.astype(np.float64) * ratio  # f32 data converted in f64: no rounding of the factor

    particles: dict[str, np.ndarray] = {}
    for name, (a, exps) in raw.items():
        a = convert(a, exps)
        if name in VECTOR_FIELDS and a.ndim == 2 and a.shape[1] == 3 and dim < 3:
            a = np.ascontiguousarray(a[:, :dim])
        particles[name] = a

    length = (0, 1, 0, 0, 0)
    t = float(np.ravel(header.get("Time", [0.0]))[0]) * (_factor(file_cgs, (0, 0, 1, 0, 0)) / _factor(target_cgs, (0, 0, 1, 0, 0)))
    box = None
    if "BoxSize" in header:
        b = np.atleast_1d(np.asarray(header["BoxSize"], dtype=np.float64))
        if b.size == 1:
            b = np.repeat(b, 3)
        if periodic_flag != 0 and np.any(b > 0):
            box = convert(b, length)[:dim].copy()
    return Snapshot(
        particles=particles,
        time=t,
        dim=dim,
        box_size=box,
        units=target,
        parameters=_nest(flat),
        header=header,
        code=code,
    )
