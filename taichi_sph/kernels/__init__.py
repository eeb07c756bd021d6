"""SPH smoothing kernels behind one interface (:class:`~taichi_sph.kernels.base.Kernel`).

Adding a kernel is one file (a :class:`Kernel` subclass) and one line in :data:`REGISTRY`.
The classes load on first use, so the names are known without loading Taichi (scene
parameters list them).
"""
import importlib

#: kernel name -> "module:class" in this package
REGISTRY = {
    "cubic_spline": "cubic_spline:CubicSpline",
    "wendland_c2": "wendland_c2:WendlandC2",
    "exponential": "exponential:Exponential",
}
NAMES = tuple(REGISTRY)


def kernel_class(name: str):
    """The :class:`Kernel` subclass called ``name``."""
    if name not in REGISTRY:
        raise ValueError(f"kernel={name!r}: allowed values are {', '.join(REGISTRY)}")
    module, cls = REGISTRY[name].split(":")
    return getattr(importlib.import_module(f".{module}", __name__), cls)


def make_kernel(name: str, dim: int):
    """The kernel called ``name`` for ``dim`` dimensions."""
    return kernel_class(name)(dim)


def __getattr__(attr):
    """``KERNELS`` (name -> class), ``Kernel`` and the kernel classes, loaded on first use."""
    if attr == "KERNELS":
        return {name: kernel_class(name) for name in REGISTRY}
    if attr == "Kernel":
        return importlib.import_module(".base", __name__).Kernel
    for name, where in REGISTRY.items():
        if where.split(":")[1] == attr:
            return kernel_class(name)
    raise AttributeError(f"module {__name__!r} has no attribute {attr!r}")
