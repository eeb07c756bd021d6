"""The particle store: Taichi fields in structure-of-arrays layout.

One object owns every per-particle field of a run. Fields are allocated once,
to capacity (Taichi fields cannot be resized), and only those the run's physics
asks for: a gravity-only orbit has no density or internal energy, a shock tube
no potential. Host code reads and writes them as numpy arrays by name: many
fields at once through one kernel per group of fields (:meth:`ParticleStore.read`,
:meth:`ParticleStore.write`), since Taichi's own ``to_numpy``/``from_numpy``
compile a kernel per field and direction (~0.1 s each, cold) for every new store.
"""

from dataclasses import dataclass

import numpy as np
import taichi as ti

from . import backend


@dataclass(frozen=True)
class FieldSpec:
    """A per-particle quantity: ``vector`` fields have ``dim`` components."""

    name: str
    vector: bool = False
    integer: bool = False
    doc: str = ""


#: Every field a module may request, by name. Modules declare which they need.
FIELD_SPECS = {
    s.name: s
    for s in (
        FieldSpec("x", True, doc="position"),
        FieldSpec("v", True, doc="velocity"),
        FieldSpec("a", True, doc="acceleration"),
        FieldSpec("m", doc="mass"),
        FieldSpec("h", doc="smoothing length (kernel support 2h)"),
        FieldSpec("id", integer=True, doc="particle id"),
        FieldSpec("u", doc="specific internal energy"),
        FieldSpec("dudt", doc="rate of change of u"),
        FieldSpec("rho", doc="SPH density"),
        FieldSpec("P", doc="pressure"),
        FieldSpec("pterm", doc="P / (Omega rho^2), the pressure term of the momentum equation"),
        FieldSpec("cs", doc="sound speed"),
        FieldSpec("omega", doc="grad-h correction factor Omega (Price 2012 eq. 12)"),
        FieldSpec("divv", doc="velocity divergence"),
        FieldSpec("curlv", doc="magnitude of the velocity curl"),
        FieldSpec("vsig", doc="the Courant condition's speed: max |mu_ij| or max v_sig,ij (SPHHydro.courant_dt)"),
        FieldSpec("dt_i", doc="the particle's own time-step limit"),
        FieldSpec("n_ngb", integer=True, doc="neighbour count"),
        FieldSpec("mat", integer=True, doc="material id (SWIFT numbering)"),
        FieldSpec("origin", integer=True, doc="0 target, 1 impactor, ..."),
        FieldSpec("pot", doc="gravitational potential per unit mass"),
        FieldSpec("T", doc="temperature estimate (K), for output"),
        FieldSpec("balsara", doc="Balsara (1995) switch factor f_i"),
        FieldSpec("h_done", integer=True, doc="1 once the grad-h iteration converged this step"),
        FieldSpec("active", integer=True, doc="1 if the particle's step ends now (individual time steps)"),
        FieldSpec("time_bin", integer=True, doc="time bin k: the particle's step is the block's / 2^k"),
        FieldSpec("bin_new", integer=True, doc="the bin a particle's own limits ask for (before the limiter)"),
        FieldSpec("tick_start", integer=True, doc="start of the particle's step, in ticks of the block"),
        FieldSpec("tick_end", integer=True, doc="end of the particle's step, in ticks of the block"),
        FieldSpec("dv_owed", True, doc="pair kicks received during the step, paid at its end (individual time steps)"),
        FieldSpec("du_owed", doc="the same for u"),
        FieldSpec("dx_owed", True, doc="the displacement the owed kicks would have made by the step's end"),
        FieldSpec("a_grav", True, doc="individual steps: all gravity at a block's boundary, inside a block its frozen far part"),
    )
}


PERMUTE_GROUP = 16  # fields per permutation kernel
TRANSFER_GROUP = 16  # fields per host-transfer kernel (read/write)


class ParticleStore:
    """Fields for up to ``capacity`` particles in ``dim`` dimensions.

    ``names`` lists the fields to allocate (see :data:`FIELD_SPECS`); extra
    named fields can be requested later with :meth:`require` (e.g. integrator
    state), before the first kernel that uses them compiles.
    """

    def __init__(self, capacity: int, dim: int, names, permutable: bool = False):
        if capacity < 1:
            raise ValueError(f"capacity={capacity}: must be at least 1")
        if dim not in (1, 2, 3):
            raise ValueError(f"dim={dim}: allowed values are 1, 2, 3")
        self.capacity = int(capacity)
        self.dim = dim
        self.n = 0
        self.writes = 0  # host writes and permutations so far (a cache of derived values checks it)
        self.real = backend.current().real
        self.np_real = backend.current().numpy_real
        self.fields: dict[str, ti.Field] = {}
        self._permute = None  # (field names, kernel) of the last permute()
        self._transfers = {}  # (to_host, field names) -> what _transfer_kernels returns
        self.require(*names)
        # permute()'s scratch, one field per kind, allocated with the store's own fields: a field made
        # after a kernel ran costs Taichi a new SNode tree, of which a process has a few hundred
        self._scratch = {}
        if permutable:
            for dtype, n in ((self.real, 0), (self.real, dim), (ti.i32, 0)):
                self._scratch[(dtype, n)] = ti.Vector.field(n, dtype, capacity) if n else ti.field(dtype, capacity)

    def require(self, *names, like: str | None = None):
        """Allocate fields by name if missing. ``like=NAME`` allocates new names shaped as NAME."""
        for name in names:
            if name in self.fields:
                continue
            spec = FIELD_SPECS.get(name) or (FIELD_SPECS[like] if like else None)
            if spec is None:
                raise KeyError(f"unknown particle field {name!r}; known: {', '.join(FIELD_SPECS)}")
            dtype = ti.i32 if spec.integer else self.real
            if spec.vector:
                self.fields[name] = ti.Vector.field(self.dim, dtype, shape=self.capacity)
            else:
                self.fields[name] = ti.field(dtype, shape=self.capacity)
        return self

    def __getattr__(self, name):
        fields = self.__dict__.get("fields", {})
        if name in fields:
            return fields[name]
        raise AttributeError(name)

    def has(self, name: str) -> bool:
        return name in self.fields

    def layout(self, name: str) -> tuple[tuple[int, ...], np.dtype]:
        """Shape (capacity rows) and numpy dtype of a field's whole array."""
        field = self.fields[name]
        integer = field.dtype == ti.i32
        shape = (self.capacity, field.n) if hasattr(field, "n") else (self.capacity,)
        return shape, np.dtype(np.int32 if integer else self.np_real)

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        """Set the particle count and copy numpy arrays (internal units) into fields."""
        n = len(next(iter(arrays.values())))
        if n > self.capacity:
            raise ValueError(f"{n} particles exceed the store's capacity {self.capacity}")
        self.write(arrays, n)
        self.n = n

    def get(self, name: str) -> np.ndarray:
        """A copy of the first ``n`` entries of a field."""
        return self.fields[name].to_numpy()[: self.n]

    def export(self, names=None) -> dict[str, np.ndarray]:
        """Copies of the first ``n`` entries of the fields ``names`` (default all)."""
        return self.read(names)

    def read(self, names=None, rows: int | None = None) -> dict[str, np.ndarray]:
        """Copies of the first ``rows`` (default ``n``) entries of the fields ``names`` (default all)."""
        names = tuple(names or self.fields)
        rows = self.n if rows is None else int(rows)
        out = {}
        for group, cols, kernel in self._transfer_kernels(True, names):
            reals, ints = (np.zeros((rows, max(c, 1)), dtype) for c, dtype in zip(cols, (self.np_real, np.int32)))
            kernel(reals, ints, rows)
            for name, integer, off, ncomp in group:
                buf = ints if integer else reals
                out[name] = buf[:, off].copy() if ncomp == 0 else buf[:, off:off + ncomp].copy()
        return out

    def write(self, arrays: dict[str, np.ndarray], rows: int) -> None:
        """Copy ``arrays`` (name -> ``rows`` entries) into the first ``rows`` entries of their fields;
        the entries beyond stay as they are."""
        checked = {}
        for name, values in arrays.items():
            shape, dtype = self.layout(name)
            values = np.asarray(values)
            if values.shape[0] != rows:
                raise ValueError(f"particle field {name!r} has {values.shape[0]} rows, expected {rows}")
            checked[name] = values.reshape((rows, *shape[1:])).astype(dtype, copy=False)
        self.writes += 1
        for group, cols, kernel in self._transfer_kernels(False, tuple(checked)):
            reals, ints = (np.zeros((rows, max(c, 1)), dtype) for c, dtype in zip(cols, (self.np_real, np.int32)))
            for name, integer, off, ncomp in group:
                buf = ints if integer else reals
                if ncomp == 0:
                    buf[:, off] = checked[name]
                else:
                    buf[:, off:off + ncomp] = checked[name]
            kernel(reals, ints, rows)

    def _transfer_kernels(self, to_host: bool, names: tuple):
        """[(group, (real columns, int columns), kernel)] copying the fields ``names`` between the store
        and two host buffers (reals, ints; one column per component), up to ``TRANSFER_GROUP`` fields a
        kernel; ``group``: (name, integer, first column, components or 0 for a scalar) per field.
        Built once per set of names and direction."""
        key = (to_host, names)
        if key not in self._transfers:
            kernels = []
            for s in range(0, len(names), TRANSFER_GROUP):
                group, cols = [], [0, 0]
                for name in names[s:s + TRANSFER_GROUP]:
                    field = self.fields[name]
                    integer = field.dtype == ti.i32
                    ncomp = field.n if hasattr(field, "n") else 0
                    group.append((name, integer, cols[integer], ncomp))
                    cols[integer] += max(ncomp, 1)
                kernels.append((group, tuple(cols), self._transfer_kernel(to_host, group)))
            self._transfers[key] = kernels
        return self._transfers[key]

    def _transfer_kernel(self, to_host: bool, group):
        fields = [self.fields[name] for name, *_ in group]
        spec = [(integer, off, ncomp) for _, integer, off, ncomp in group]

        @ti.kernel
        def transfer(reals: ti.types.ndarray(ndim=2), ints: ti.types.ndarray(ndim=2), rows: ti.i32):
            for i in range(rows):
                for k in ti.static(range(len(fields))):
                    integer, off, ncomp = ti.static(spec[k])
                    if ti.static(ncomp == 0):
                        if ti.static(to_host):
                            if ti.static(integer):
                                ints[i, off] = fields[k][i]
                            else:
                                reals[i, off] = fields[k][i]
                        else:
                            if ti.static(integer):
                                fields[k][i] = ints[i, off]
                            else:
                                fields[k][i] = reals[i, off]
                    else:
                        for c in ti.static(range(ncomp)):
                            if ti.static(to_host):
                                if ti.static(integer):
                                    ints[i, off + c] = fields[k][i][c]
                                else:
                                    reals[i, off + c] = fields[k][i][c]
                            else:
                                if ti.static(integer):
                                    fields[k][i][c] = ints[i, off + c]
                                else:
                                    fields[k][i][c] = reals[i, off + c]

        return transfer

    def permute(self, order, n: int) -> None:
        """Reorder every field on the device: entry s becomes old entry ``order[s]`` (``order``
        an i32 field holding a permutation of 0..n-1). Kernels of up to ``PERMUTE_GROUP`` fields
        (Taichi unrolls each), built when the set of fields changes. Only for a store made ``permutable``."""
        if not self._scratch:
            raise RuntimeError("permute(): this particle store was not made permutable")
        names = tuple(self.fields)
        if self._permute is None or self._permute[0] != names:
            groups = [names[s:s + PERMUTE_GROUP] for s in range(0, len(names), PERMUTE_GROUP)]
            self._permute = (names, [self._permute_kernel([self.fields[k] for k in g]) for g in groups])
        self.writes += 1
        for kernel in self._permute[1]:
            kernel(order, n)

    def _permute_kernel(self, fields):
        tmp = [self._scratch[(f.dtype, f.n if hasattr(f, "n") else 0)] for f in fields]

        @ti.kernel
        def permute(order: ti.template(), n: ti.i32):
            for k in ti.static(range(len(fields))):
                for s in range(n):
                    tmp[k][s] = fields[k][order[s]]
                for s in range(n):
                    fields[k][s] = tmp[k][s]

        return permute


#: Checks of initial-condition arrays: field -> (test on finite values, what the field must be).
_VALUE_RULES = {
    "m": (lambda a: a > 0, "> 0"),
    "h": (lambda a: a > 0, "> 0"),
    "u": (lambda a: a >= 0, ">= 0"),
}
_FLOAT_FIELDS = ("x", "v", "m", "h", "u")
_INTEGER_FIELDS = ("id", "mat", "origin")


def check_particles(arrays: dict, dim: int, where: str = "initial conditions", names: dict | None = None) -> None:
    """Raise ``ValueError`` (one line) unless the initial particle arrays are usable.

    Every array has one row per particle; ``x`` and ``v`` have ``dim`` columns;
    x, v, m, h, u are finite numbers with m > 0, h > 0, u >= 0; id, mat, origin
    are integers. The message names the field (``names`` maps field names to the
    file's dataset names), the first bad particle (index and ID) and its value.
    """
    names = names or {}
    label = lambda k: names.get(k, k)  # noqa: E731
    if "x" not in arrays or "m" not in arrays:
        raise ValueError(f"{where}: positions (x) and masses (m) are required")
    x = np.asarray(arrays["x"])
    n = x.shape[0] if x.ndim else 0
    if n == 0:
        raise ValueError(f"{where}: no particles")
    ids = arrays.get("id")

    def who(i):
        return f"particle {i}" + (f" (ID {int(np.asarray(ids)[i])})" if ids is not None else "")

    for k, a in arrays.items():
        a = np.asarray(a)
        if a.ndim == 0 or a.shape[0] != n:
            raise ValueError(f"{where}: {label(k)} has {a.shape[0] if a.ndim else 0} rows, "
                             f"{label('x')} has {n}: every array needs one row per particle")
        if k in ("x", "v"):
            cols = a.shape[1] if a.ndim == 2 else (1 if a.ndim == 1 else -1)
            if cols != dim or (a.ndim == 1 and dim != 1):
                raise ValueError(f"{where}: {label(k)} has shape {a.shape}: expected ({n}, {dim})")
        if k in _FLOAT_FIELDS:
            if a.dtype.kind not in "fiu":
                raise ValueError(f"{where}: {label(k)} is of type {a.dtype}: expected numbers")
            flat = a.reshape(n, -1).astype(np.float64)
            bad = ~np.isfinite(flat).all(axis=1)
            if bad.any():
                i = int(np.argmax(bad))
                raise ValueError(f"{where}: {label(k)} of {who(i)} is {flat[i].tolist()}: must be finite")
            if k in _VALUE_RULES:
                test, rule = _VALUE_RULES[k]
                bad = ~test(flat[:, 0])
                if bad.any():
                    i = int(np.argmax(bad))
                    raise ValueError(f"{where}: {label(k)} of {who(i)} is {flat[i, 0]:.6g}: must be {rule}")
        if k in _INTEGER_FIELDS and a.dtype.kind not in "iu":
            if a.dtype.kind != "f" or not np.all(np.isfinite(a)) or not np.all(a == np.round(a)):
                raise ValueError(f"{where}: {label(k)} must hold integers (got {a.dtype})")
