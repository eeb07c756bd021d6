"""Tabulated equations of state (SESAME, ANEOS) in SWIFT/WoMa's planetary table format.

Table files
-----------
The format of SWIFT (src/equation_of_state/planetary/sesame.h) and WoMa (eos/sesame.py,
Ruiz-Bonilla et al. 2021, MNRAS 500, 2861): ``#`` header lines, a version date,
``num_rho num_T``, the density grid (kg/m^3), the temperature grid (K), then
``num_rho * num_T`` rows ``u P c s`` (J/kg, Pa, m/s, J/(kg K)), density varying fastest.
WoMa ships them in ``woma/data/`` (``pip install -e '.[tables]'``); ``eos_tables=DIR``
names any other folder.

Preparation at load, as WoMa's ``prepare_table_SESAME`` and SWIFT: a first grid value of
0 (SESAME's rho and T start at 0) becomes 1e-5 of the next, so logs exist; negative
pressures become 0 (no tension); along each isotherm P is made non-decreasing in rho,
and along each density u non-decreasing in T, by carrying the running maximum forward.
u is floored at ``U_FLOOR_FRACTION`` of the smallest positive u, c at the smallest
positive c.

Evaluation
----------
P, c, T and s of (rho, u) follow SWIFT's ``SESAME_pressure_from_internal_energy`` (the
same scheme as WoMa's ``P_u_rho``): the u(rho, T) grid is inverted column by column.
With i the density node below log rho (binary search), the temperature node j below
log u is found by binary search in each of the columns i and i+1 (u(rho_i, T_j) is
monotonic in j); the value is interpolated linearly in log u within each column, then
linearly in log rho between the columns.  P and c are interpolated in their logs where
all four corner values are > 0, otherwise linearly; T in log T; s linearly.  At a grid
node the result is the node's own value.  (Resampling onto a regular (log rho, log u)
grid would save the two searches but lose exactness at the nodes and agreement with
SWIFT; the EOS is evaluated once per particle per step, far below the neighbour loops.)

Outside the table every coordinate is clamped to its edge (rho to the density grid, u
to the column's range u(rho_i, T_0)..u(rho_i, T_last): below the coldest state the
coldest values are used, as SWIFT does); each clamped evaluation is counted by edge
(``clamped`` in the run summary).  ``energy_at_temperature``: u(rho, T) bilinear in
(log rho, log T) of log u.

Vapour fraction
---------------
ANEOS tables in this format carry the liquid-vapour dome as a Maxwell construction: on
an isotherm below the critical point P is constant across the two-phase densities.
:meth:`Table.dome` finds that plateau per isotherm, giving the coexisting liquid and
vapour states and their entropies s_l(T), s_v(T); a particle's vapour mass fraction is
the lever rule in specific entropy, x = (s - s_l(T)) / (s_v(T) - s_l(T)) clipped to
[0, 1] (Nakajima & Stevenson 2014, EPSL 408, 37, section 2; Lock et al. 2018, JGR
Planets 123, 910), and above the critical temperature x = 1 where s exceeds the
critical point's entropy, else 0 (the "vapour-like" supercritical fluid of Lock &
Stewart 2017, JGR Planets 122, 950).
"""
# (no "from __future__ import annotations": Taichi kernels need real annotation objects)

import functools
import importlib.util
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import taichi as ti

from .base import PlanetaryEOS
from .materials import TableMaterial, select

#: u is floored at this fraction of the table's smallest positive u (so log u exists).
U_FLOOR_FRACTION = 1e-3
#: Relative pressure tolerance of a Maxwell plateau, and its fewest nodes.
PLATEAU_RTOL = 1e-6
PLATEAU_MIN_NODES = 3
#: Edges counted by ``clamped``.
CLAMP_EDGES = ("rho_low", "rho_high", "u_low", "u_high")

INSTALL_HINT = ("install WoMa's tables with pip install -e '.[tables]' (or pip install woma), "
                "or give a folder holding the file with --set eos_tables=DIR")


class TableNotFound(ValueError):
    """A material's table file is not where it was looked for (a bad-input error)."""


def woma_data_dir() -> Path | None:
    """WoMa's ``data`` folder if the package is installed (found without importing it)."""
    spec = importlib.util.find_spec("woma")
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(list(spec.submodule_search_locations)[0]) / "data"


def table_path(m: TableMaterial, tables: str | None = None) -> Path:
    """The table file of material ``m``: in ``tables`` if given, else in WoMa's data folder."""
    folder = Path(tables).expanduser() if tables else woma_data_dir()
    if folder is None:
        raise TableNotFound(f"material {m.name} ({m.mat_id}) needs the table {m.file}: WoMa is not "
                                f"installed; {INSTALL_HINT}")
    path = folder / m.file
    if not path.is_file():
        where = f"eos_tables={tables}" if tables else f"WoMa's data folder {folder}"
        raise TableNotFound(f"material {m.name} ({m.mat_id}) needs the table {m.file}, not found in "
                                f"{where}; {INSTALL_HINT}")
    return path


@dataclass(frozen=True)
class Table:
    """One prepared table, SI: ``rho`` (n_rho,), ``T`` (n_T,), ``u``, ``P``, ``c``, ``s`` (n_rho, n_T)."""

    name: str
    path: str
    rho: np.ndarray
    T: np.ndarray
    u: np.ndarray
    P: np.ndarray
    c: np.ndarray
    s: np.ndarray
    #: table values changed by the preparation (module docstring), for the summary
    prepared: int

    @property
    def shape(self) -> tuple[int, int]:
        return self.u.shape

    def reference_density(self, T=300.0, P=1e5) -> float:
        """Density (kg/m^3) of the condensed state at temperature ``T`` (K, nearest isotherm) and
        pressure ``P`` (Pa): the densest crossing of P on that isotherm, linear in log rho."""
        j = int(np.argmin(np.abs(np.log(self.T / T))))
        col = self.P[:, j]
        above = np.nonzero(col >= P)[0]
        i = int(above[0]) if len(above) else len(col) - 1
        if i == 0:
            return float(self.rho[0])
        w = (P - col[i - 1]) / max(col[i] - col[i - 1], 1e-300)
        return float(np.exp((1 - w) * np.log(self.rho[i - 1]) + w * np.log(self.rho[i])))

    @functools.cached_property
    def dome(self) -> dict | None:
        """The liquid-vapour dome from the Maxwell plateaus (module docstring), or None if the
        table has none: ``T`` (K), ``rho_l``, ``rho_v`` (kg/m^3), ``s_l``, ``s_v`` (J/(kg K))
        per isotherm below the critical point, and ``T_crit``, ``s_crit``."""
        rows = []
        for j in range(len(self.T)):
            col = self.P[:, j]
            flat = (col[1:] > 0) & (np.abs(np.diff(col)) <= PLATEAU_RTOL * col[1:])
            if not flat.any():
                continue
            # the longest run of flat intervals: nodes a..b
            edges = np.diff(np.concatenate(([0], flat.astype(np.int8), [0])))
            starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
            k = int(np.argmax(ends - starts))
            a, b = int(starts[k]), int(ends[k])
            if b - a + 1 >= PLATEAU_MIN_NODES:
                rows.append((self.T[j], self.rho[b], self.rho[a], self.s[b, j], self.s[a, j]))
        if len(rows) < 2:
            return None
        T, rho_l, rho_v, s_l, s_v = (np.array(c) for c in zip(*rows))
        return {"T": T, "rho_l": rho_l, "rho_v": rho_v, "s_l": s_l, "s_v": s_v,
                "T_crit": float(T[-1]), "s_crit": float(0.5 * (s_l[-1] + s_v[-1]))}

    def vapour_fraction(self, T, s):
        """Vapour mass fraction per state (T in K, s in J/(kg K)) by the entropy lever rule
        (module docstring); None if the table has no dome."""
        d = self.dome
        if d is None:
            return None
        T = np.asarray(T, dtype=np.float64)
        s = np.asarray(s, dtype=np.float64)
        s_l = np.interp(T, d["T"], d["s_l"])
        s_v = np.interp(T, d["T"], d["s_v"])
        x = np.clip((s - s_l) / np.maximum(s_v - s_l, 1e-300), 0.0, 1.0)
        return np.where(T > d["T_crit"], (s > d["s_crit"]).astype(np.float64), x)


def read_table(path) -> Table:
    """Read and prepare a table file (module docstring)."""
    path = Path(path)
    with open(path) as f:
        line = f.readline()
        while line.startswith("#"):
            line = f.readline()
        try:
            n_rho, n_T = (int(v) for v in f.readline().split())
            values = np.array(f.read().split(), dtype=np.float64)
        except ValueError as err:
            raise ValueError(f"{path}: not a SWIFT/WoMa planetary table ({err})") from None
    if n_rho < 2 or n_T < 2 or values.size != n_rho + n_T + 4 * n_rho * n_T:
        raise ValueError(f"{path}: not a SWIFT/WoMa planetary table (num_rho {n_rho}, num_T {n_T}, "
                         f"{values.size} numbers)")
    rho = values[:n_rho].copy()
    T = values[n_rho:n_rho + n_T].copy()
    rows = values[n_rho + n_T:].reshape(n_T, n_rho, 4)
    u, P, c, s = (np.ascontiguousarray(rows[:, :, k].T) for k in range(4))
    for grid in (rho, T):
        if grid[0] <= 0:
            grid[0] = 1e-5 * grid[1]
    if np.any(np.diff(rho) <= 0) or np.any(np.diff(T) <= 0):
        raise ValueError(f"{path}: density and temperature grids must increase")
    before = (u.copy(), P.copy(), c.copy())
    P = np.maximum.accumulate(np.maximum(P, 0.0), axis=0)
    u = np.maximum.accumulate(u, axis=1)
    u = np.maximum(u, U_FLOOR_FRACTION * u[u > 0].min())
    c = np.maximum(c, c[c > 0].min())
    prepared = int(sum(np.count_nonzero(a != b) for a, b in zip((u, P, c), before)))
    return Table(path.stem, str(path), rho, T, u, P, c, s, prepared)


@functools.lru_cache(maxsize=None)
def load_table(path: str) -> Table:
    """:func:`read_table`, cached per path (tables are read once per process)."""
    return read_table(path)


@ti.data_oriented
class Tabulated(PlanetaryEOS):
    """Tabulated EOS for the table materials of one run (see module docstring).

    Parameters
    ----------
    materials : names or ids of :class:`~taichi_sph.eos.materials.TableMaterial`\\ s.
    tables : folder holding the table files (default: WoMa's data folder).
    """

    name = "tabulated"
    EXTRA = ("s", None)

    def __init__(self, materials, tables: str | None = None):
        mats = select(materials, TableMaterial)
        self.materials = mats
        self.material_ids = tuple(m.mat_id for m in mats)
        self.n_mat = len(mats)
        self.tables = tuple(load_table(str(table_path(m, tables))) for m in mats)
        self.n_rho = max(t.shape[0] for t in self.tables)
        self.n_T = max(t.shape[1] for t in self.tables)
        self.units = None
        self.log_rho = None

    # ------------------------------------------------------------------ host side
    def bind(self, units) -> None:
        """Convert the tables to ``units`` and copy them into Taichi fields (slot, rho, T)."""
        from .. import backend

        real = backend.current().real
        dtype = backend.current().numpy_real
        if self.log_rho is None:
            self.log_rho = ti.field(real, shape=(self.n_mat, self.n_rho))
            self.log_T = ti.field(real, shape=(self.n_mat, self.n_T))
            self.log_u, self.P, self.c, self.s = (ti.field(real, shape=(self.n_mat, self.n_rho, self.n_T))
                                                  for _ in range(4))
            self.dims = ti.field(ti.i32, shape=(self.n_mat, 2))
            self.clamped = ti.field(ti.i64, shape=len(CLAMP_EDGES))
        grids = {k: np.zeros((self.n_mat, self.n_rho, self.n_T)) for k in ("log_u", "P", "c", "s")}
        log_rho = np.zeros((self.n_mat, self.n_rho))
        log_T = np.zeros((self.n_mat, self.n_T))
        for k, t in enumerate(self.tables):
            nr, nt = t.shape
            log_rho[k, :nr] = np.log(t.rho / units.density)
            log_T[k, :nt] = np.log(t.T)
            grids["log_u"][k, :nr, :nt] = np.log(t.u / units.specific_energy)
            grids["P"][k, :nr, :nt] = t.P / units.pressure
            grids["c"][k, :nr, :nt] = t.c / units.velocity
            grids["s"][k, :nr, :nt] = t.s
        self.log_rho.from_numpy(log_rho.astype(dtype))
        self.log_T.from_numpy(log_T.astype(dtype))
        for key, value in grids.items():
            getattr(self, key).from_numpy(value.astype(dtype))
        self.dims.from_numpy(np.array([t.shape for t in self.tables], dtype=np.int32))
        self.clamped.fill(0)
        self.units = units

    def clamp_counts(self) -> dict:
        """Evaluations clamped to each table edge since :meth:`bind`."""
        if self.units is None:
            return dict.fromkeys(CLAMP_EDGES, 0)
        return dict(zip(CLAMP_EDGES, (int(v) for v in self.clamped.to_numpy())))

    def describe(self) -> dict:
        return {
            "name": self.name,
            "materials": [{**m.as_dict(), "path": t.path, "num_rho": t.shape[0], "num_T": t.shape[1],
                           "values_prepared": t.prepared} for m, t in zip(self.materials, self.tables)],
            "interpolation": "SWIFT sesame.h: per-column search in log u, bilinear in (log rho, log u); "
                             "P, c in log where positive, T in log, s linear",
            "clamped": self.clamp_counts(),
        }

    # ------------------------------------------------------------------ Taichi side
    @ti.func
    def _search(self, grid: ti.template(), s, i, n, x):
        """Index j in [0, n-2] with grid[s, i, j] <= x < grid[s, i, j+1] (ends clamped), for
        grid rows given as grid[s, i, :] (i < 0: the 2-d grid[s, :])."""
        lo = 0
        hi = n - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            g = 0.0
            if ti.static(len(grid.shape) == 3):
                g = grid[s, i, mid]
            else:
                g = grid[s, mid]
            if g <= x:
                lo = mid
            else:
                hi = mid
        return lo

    @ti.func
    def _weight(self, x, a, b, low_edge: ti.template(), high_edge: ti.template()):
        """(x - a)/(b - a) clamped to [0, 1], counting the clamps (0 for a zero-width interval)."""
        w = 0.0
        if x < a:
            ti.atomic_add(self.clamped[low_edge], 1)
        elif x > b:
            w = 1.0
            ti.atomic_add(self.clamped[high_edge], 1)
        elif b > a:
            w = (x - a) / (b - a)
        return w

    @ti.func
    def _locate(self, rho, u, s):
        """(i, w_rho, j1, w1, j2, w2): density node and weight, and in columns i and i+1 the
        energy node and weight, for (rho, u) in internal units."""
        n_rho = self.dims[s, 0]
        n_T = self.dims[s, 1]
        lr = ti.log(ti.max(rho, 1e-30))
        lu = ti.log(ti.max(u, 1e-30))
        i = self._search(self.log_rho, s, -1, n_rho, lr)
        wr = self._weight(lr, self.log_rho[s, i], self.log_rho[s, i + 1], 0, 1)
        j1 = self._search(self.log_u, s, i, n_T, lu)
        w1 = self._weight(lu, self.log_u[s, i, j1], self.log_u[s, i, j1 + 1], 2, 3)
        j2 = self._search(self.log_u, s, i + 1, n_T, lu)
        w2 = self._weight(lu, self.log_u[s, i + 1, j2], self.log_u[s, i + 1, j2 + 1], 2, 3)
        return i, wr, j1, w1, j2, w2

    @ti.func
    def _blend(self, q: ti.template(), s, i, wr, j1, w1, j2, w2, in_log: ti.template()):
        """The bilinear value of field ``q`` (in its log where all four corners are > 0 if ``in_log``)."""
        q1 = q[s, i, j1]
        q2 = q[s, i, j1 + 1]
        q3 = q[s, i + 1, j2]
        q4 = q[s, i + 1, j2 + 1]
        out = (1.0 - wr) * ((1.0 - w1) * q1 + w1 * q2) + wr * ((1.0 - w2) * q3 + w2 * q4)
        if ti.static(in_log):
            if q1 > 0.0 and q2 > 0.0 and q3 > 0.0 and q4 > 0.0:
                out = ti.exp((1.0 - wr) * ((1.0 - w1) * ti.log(q1) + w1 * ti.log(q2))
                             + wr * ((1.0 - w2) * ti.log(q3) + w2 * ti.log(q4)))
        return out

    @ti.func
    def pressure_soundspeed(self, rho, u, mat):
        """(P, c_s) in internal units for material id ``mat``; NaN for an id not bound here."""
        s = self.slot(mat)
        sc = ti.max(s, 0)
        i, wr, j1, w1, j2, w2 = self._locate(rho, u, sc)
        P = self._blend(self.P, sc, i, wr, j1, w1, j2, w2, True)
        c = self._blend(self.c, sc, i, wr, j1, w1, j2, w2, True)
        if s < 0:
            P = ti.math.nan
            c = ti.math.nan
        return P, c

    @ti.func
    def temperature(self, rho, u, mat):
        """T in kelvin, interpolated in log T (NaN if ``mat`` unknown)."""
        return self._value(rho, u, mat, 1)

    @ti.func
    def entropy(self, rho, u, mat):
        """Specific entropy in J/(kg K), interpolated linearly (NaN if ``mat`` unknown)."""
        return self._value(rho, u, mat, 2)

    @ti.func
    def _value(self, rho, u, mat, which: ti.template()):
        """T (``which`` 1, in log T) or s (2, linear) at (rho, u); NaN if ``mat`` is not bound."""
        s = self.slot(mat)
        sc = ti.max(s, 0)
        i, wr, j1, w1, j2, w2 = self._locate(rho, u, sc)
        out = 0.0
        if ti.static(which == 1):
            lt1 = (1.0 - w1) * self.log_T[sc, j1] + w1 * self.log_T[sc, j1 + 1]
            lt2 = (1.0 - w2) * self.log_T[sc, j2] + w2 * self.log_T[sc, j2 + 1]
            out = ti.exp((1.0 - wr) * lt1 + wr * lt2)
        else:
            out = self._blend(self.s, sc, i, wr, j1, w1, j2, w2, False)
        if s < 0:
            out = ti.math.nan
        return out

    @ti.func
    def extra(self, rho, u, mat):
        """The host evaluation's extra column: the specific entropy."""
        return self.entropy(rho, u, mat)

    @ti.func
    def energy_at_temperature(self, rho, T, mat):
        """u(rho, T) in internal units (T in kelvin): bilinear in (log rho, log T) of log u."""
        s = self.slot(mat)
        sc = ti.max(s, 0)
        lr = ti.log(ti.max(rho, 1e-30))
        lt = ti.log(ti.max(T, 1e-30))
        i = self._search(self.log_rho, sc, -1, self.dims[sc, 0], lr)
        wr = self._weight(lr, self.log_rho[sc, i], self.log_rho[sc, i + 1], 0, 1)
        j = self._search(self.log_T, sc, -1, self.dims[sc, 1], lt)
        wt = ti.min(ti.max((lt - self.log_T[sc, j]) / (self.log_T[sc, j + 1] - self.log_T[sc, j]), 0.0), 1.0)
        lu = ((1.0 - wr) * ((1.0 - wt) * self.log_u[sc, i, j] + wt * self.log_u[sc, i, j + 1])
              + wr * ((1.0 - wt) * self.log_u[sc, i + 1, j] + wt * self.log_u[sc, i + 1, j + 1]))
        u = ti.exp(lu)
        if s < 0:
            u = ti.math.nan
        return u
