"""Time integrators behind one interface (:class:`~taichi_sph.integrators.base.Integrator`).

``leapfrog`` (KDK, order 2, 1 force evaluation per step), ``rkf12`` / ``rkf45``
(adaptive Runge-Kutta-Fehlberg, orders 1 and 4 as propagated), ``pc`` (Euler
predictor, trapezoidal corrector: order 2, 2 evaluations per step) and ``auto``
(rkf12 switching to pc when that is cheaper, after Benz 1986).

Adding an integrator is one file (an :class:`Integrator` subclass whose ``name`` is its key)
and one line in :data:`REGISTRY`. The classes load on first use, so the names are known
without loading Taichi (scene parameters list them).
"""
import importlib

#: integrator name -> "module:class" in this package
REGISTRY = {
    "leapfrog": "leapfrog:Leapfrog",
    "rkf12": "rkf:RKF12",
    "rkf45": "rkf:RKF45",
    "pc": "predictor_corrector:PredictorCorrector",
    "auto": "auto:Auto",
}
NAMES = tuple(REGISTRY)


def integrator_class(name: str):
    """The :class:`Integrator` subclass called ``name``."""
    if name not in REGISTRY:
        raise ValueError(f"integrator={name!r}: allowed values are {', '.join(REGISTRY)}")
    module, cls = REGISTRY[name].split(":")
    return getattr(importlib.import_module(f".{module}", __name__), cls)


def make_integrator(name: str, system):
    return integrator_class(name)(system)


def __getattr__(attr):
    """``INTEGRATORS`` (name -> class), ``Integrator`` and the integrator classes, loaded on first use."""
    if attr == "INTEGRATORS":
        return {name: integrator_class(name) for name in REGISTRY}
    if attr == "Integrator":
        return importlib.import_module(".base", __name__).Integrator
    for name, where in REGISTRY.items():
        if where.split(":")[1] == attr:
            return integrator_class(name)
    raise AttributeError(f"module {__name__!r} has no attribute {attr!r}")
