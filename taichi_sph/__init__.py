"""taichi-sph: smoothed particle hydrodynamics on Taichi for planetary giant impacts (Benz 1986).

The API in a few lines (REBOUND-style)::

    import taichi_sph as ts
    sim = ts.Simulation.from_scene("sod", n=200)   # a scene with parameters
    summary = sim.run(out="runs/sod")             # snapshots + summary.json
    particles = sim.particles()                   # numpy arrays, internal units

Names are imported on first use (PEP 562), so ``import taichi_sph`` does not load Taichi.
"""
import importlib

#: public name -> the module that defines it (a module itself where the name is a subpackage)
_WHERE = {
    "Simulation": ".run.simulation", "__version__": ".run.provenance", "Physics": ".physics", "Setup": ".scene",
    "available_scenes": ".scene", "load_scene": ".scene", "Param": ".params", "ParameterError": ".params",
    "cli": ".cli", "hydro": ".hydro",
}

__all__ = ["Simulation", "Physics", "Setup", "Param", "ParameterError", "load_scene", "available_scenes", "__version__"]


def __getattr__(name):
    if name not in _WHERE:
        raise AttributeError(f"module 'taichi_sph' has no attribute {name!r}")
    module = importlib.import_module(_WHERE[name], __name__)
    value = module if name in ("cli", "hydro") else getattr(module, name)
    globals()[name] = value
    return value
