"""SPH smoothing kernels behind one interface (:class:`~taichi_sph.kernels.base.Kernel`).

Adding a kernel is one file (a :class:`Kernel` subclass) and one line in the registry below.
The classes load on first use, so the names are known without loading Taichi (scene
parameters list them).
"""
import importlib

from ..registry import Registry

REGISTRY = Registry(__name__, "kernel", {
    "cubic_spline": "cubic_spline:CubicSpline",
    "wendland_c2": "wendland_c2:WendlandC2",
    "exponential": "exponential:Exponential",
})
NAMES = REGISTRY.names
kernel_class = REGISTRY.get


def make_kernel(name: str, dim: int):
    """The kernel called ``name`` for ``dim`` dimensions."""
    return kernel_class(name)(dim)


def __getattr__(attr):
    """``KERNELS`` (name -> class), ``Kernel`` and the kernel classes, loaded on first use."""
    if attr == "KERNELS":
        return REGISTRY.classes()
    if attr == "Kernel":
        return importlib.import_module(".base", __name__).Kernel
    return REGISTRY.attribute(attr)
