"""SPH smoothing kernels behind one interface (:class:`~taichi_sph.kernels.base.Kernel`).

Adding a kernel is one file (a :class:`Kernel` subclass) and one line in the registry below.
The classes load on first use, so the names are known without loading Taichi (scene
parameters list them).
"""
from ..registry import Registry

REGISTRY = Registry(__name__, "kernel", {
    "cubic_spline": "cubic_spline:CubicSpline",
    "wendland_c2": "wendland_c2:WendlandC2",
    "exponential": "exponential:Exponential",
}, table_name="KERNELS", base="base:Kernel")
NAMES = REGISTRY.names
kernel_class = REGISTRY.get


def make_kernel(name: str, dim: int):
    """The kernel called ``name`` for ``dim`` dimensions."""
    return kernel_class(name)(dim)


__getattr__ = REGISTRY.attribute  # KERNELS (name -> class), Kernel and the kernel classes, on first use
