"""The equation-of-state interface every EOS implements, and its host-side evaluation.

An EOS is a ``@ti.data_oriented`` object with

* ``name`` -- the module name reported in ``summary.json`` (``"ideal_gas"``, ``"tillotson"``, ...);
* ``bind(units)`` -- called once before any kernel compiles, with the run's
  :class:`~taichi_sph.units.UnitSystem`; converts its constants to internal units;
* ``pressure_soundspeed(rho, u, mat)`` -- a ``@ti.func`` returning ``(P, c_s)`` in
  internal units for density ``rho``, specific internal energy ``u`` and material
  id ``mat`` (ignored by single-material EOSs);
* ``material_ids`` -- the SWIFT/WoMa material ids it knows (``[0]`` for an ideal gas).

The planetary EOSs (Tillotson, tables, their mixture) also have ``slot(mat)`` (>= 0 for
a bound id), ``temperature(rho, u, mat)`` (K), ``energy_at_temperature(rho, T, mat)``
and ``extra(rho, u, mat)`` (the quantity named by ``EXTRA``), all ``@ti.func``; deriving
from :class:`PlanetaryEOS` gives them :meth:`PlanetaryEOS.evaluate_si` and
:meth:`PlanetaryEOS.energy_si` on numpy arrays in SI.
"""
# (no "from __future__ import annotations": Taichi kernels need real annotation objects)

import numpy as np
import taichi as ti


class EquationOfState:
    name = "eos"
    material_ids: tuple = (0,)

    def bind(self, units) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def describe(self) -> dict:
        """Parameters for the run summary."""
        return {"name": self.name}


class PlanetaryEOS(EquationOfState):
    """Host-side (numpy, SI) evaluation of the ``ti.func``\\ s of a planetary EOS."""

    #: (name, UnitSystem attribute of its unit or None for SI) of the ``extra`` column.
    EXTRA = ("extra", None)

    @ti.func
    def slot(self, mat):
        """Slot of material id ``mat`` in this object's fields (its place in ``material_ids``); -1 if
        not bound."""
        s = -1
        for k in ti.static(range(len(self.material_ids))):
            if mat == ti.static(self.material_ids[k]):
                s = k
        return s

    @ti.kernel
    def _host_kernel(self, rho: ti.types.ndarray(ndim=1), u: ti.types.ndarray(ndim=1),
                     mat: ti.types.ndarray(ndim=1), out: ti.types.ndarray(ndim=2)):
        for i in range(rho.shape[0]):
            P, c = self.pressure_soundspeed(rho[i], u[i], mat[i])
            out[i, 0] = P
            out[i, 1] = c
            out[i, 2] = self.temperature(rho[i], u[i], mat[i])
            out[i, 3] = self.extra(rho[i], u[i], mat[i])

    @ti.kernel
    def _host_energy_kernel(self, rho: ti.types.ndarray(ndim=1), T: ti.types.ndarray(ndim=1),
                            mat: ti.types.ndarray(ndim=1), out: ti.types.ndarray(ndim=1)):
        for i in range(rho.shape[0]):
            out[i] = self.energy_at_temperature(rho[i], T[i], mat[i])

    def _inputs(self, mat_id, a, b, a_unit, b_unit):
        from .. import backend

        if self.units is None:
            raise RuntimeError(f"{type(self).__name__}: call bind(units) first")
        a, b = np.broadcast_arrays(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
        dtype = backend.current().numpy_real
        mat = np.ascontiguousarray(np.broadcast_to(np.asarray(mat_id, dtype=np.int32), a.shape).ravel())
        return (a.shape, np.ascontiguousarray((a / a_unit).ravel(), dtype=dtype),
                np.ascontiguousarray((b / b_unit).ravel(), dtype=dtype), mat, dtype)

    def evaluate_si(self, mat_id, rho, u):
        """Run the ``ti.func``\\ s on numpy arrays in SI (kg/m^3, J/kg; broadcast).

        Returns a dict of SI arrays: ``P`` (Pa), ``c`` (m/s), ``T`` (K) and the ``EXTRA``
        quantity.  ``mat_id`` is one id or an array of ids of the same shape.
        """
        U = self.units
        shape, rho_i, u_i, mat, dtype = self._inputs(mat_id, rho, u, U.density if U else 1, U.specific_energy if U else 1)
        out = np.zeros((rho_i.size, 4), dtype=dtype)
        if rho_i.size:
            self._host_kernel(rho_i, u_i, mat, out)
        out = out.astype(np.float64)
        name, unit = self.EXTRA
        return {
            "P": (out[:, 0] * U.pressure).reshape(shape),
            "c": (out[:, 1] * U.velocity).reshape(shape),
            "T": out[:, 2].reshape(shape),
            name: (out[:, 3] * (getattr(U, unit) if unit else 1.0)).reshape(shape),
        }

    def energy_si(self, mat_id, rho, T):
        """Specific internal energy (J/kg) at density ``rho`` (kg/m^3) and temperature ``T`` (K)."""
        U = self.units
        shape, rho_i, T_i, mat, dtype = self._inputs(mat_id, rho, T, U.density if U else 1, 1.0)
        out = np.zeros(rho_i.size, dtype=dtype)
        if rho_i.size:
            self._host_energy_kernel(rho_i, T_i, mat, out)
        return (out.astype(np.float64) * U.specific_energy).reshape(shape)
