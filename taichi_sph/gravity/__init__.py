"""Self-gravity solvers behind one interface (:class:`~taichi_sph.gravity.base.GravitySolver`).

``direct``: tree-free direct summation over all pairs of kernel-softened masses
(:mod:`.direct`), the only solver so far. The classes load on first use, so the names are known
without loading Taichi.
"""
from ..registry import Registry

REGISTRY = Registry(__name__, "gravity_solver", {
    "direct": "direct:DirectGravity",
}, table_name="SOLVERS", base="base:GravitySolver")
NAMES = REGISTRY.names
solver_class = REGISTRY.get

__getattr__ = REGISTRY.attribute  # SOLVERS (name -> class), GravitySolver and the classes, on first use
