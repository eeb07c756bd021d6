"""Time integrators behind one interface (:class:`~taichi_sph.integrators.base.Integrator`).

``leapfrog`` (KDK, order 2, 1 force evaluation per step), ``rkf12`` / ``rkf45``
(adaptive Runge-Kutta-Fehlberg, orders 1 and 4 as propagated), ``pc`` (Euler
predictor, trapezoidal corrector: order 2, 2 evaluations per step) and ``auto``
(rkf12 switching to pc when that is cheaper, after Benz 1986). With
``timestep="individual"`` the leapfrog takes power-of-two time bins (:mod:`.leapfrog_bins`);
the others take global steps.

Adding an integrator is one file (an :class:`Integrator` subclass whose ``name`` is its key)
and one line in the registry below. The classes load on first use, so the names are known
without loading Taichi (scene parameters list them).
"""
from ..registry import Registry

REGISTRY = Registry(__name__, "integrator", {
    "leapfrog": "leapfrog:Leapfrog",
    "rkf12": "rkf:RKF12",
    "rkf45": "rkf:RKF45",
    "pc": "predictor_corrector:PredictorCorrector",
    "auto": "auto:Auto",
}, table_name="INTEGRATORS", base="base:Integrator")
NAMES = REGISTRY.names
integrator_class = REGISTRY.get


def make_integrator(name: str, system):
    """The integrator ``name`` for ``system``; with ``timestep="individual"`` (leapfrog only, checked
    by Physics) the leapfrog with time bins."""
    if system.physics.timestep == "individual":
        from .leapfrog_bins import LeapfrogBins

        return LeapfrogBins(system)
    return integrator_class(name)(system)


__getattr__ = REGISTRY.attribute  # INTEGRATORS (name -> class), Integrator and the classes, on first use
