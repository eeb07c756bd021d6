"""A registry of named choices (kernels, integrators) whose classes load on first use.

``REGISTRY = Registry(__name__, "kernel", {"cubic_spline": "cubic_spline:CubicSpline"})`` in a
package's ``__init__``: the names are known without importing the classes' modules (so without
loading Taichi); ``REGISTRY.get(name)`` imports the one asked for.
"""
import importlib


class Registry:
    def __init__(self, package: str, what: str, table: dict):
        self.package = package
        self.what = what  # the parameter's name in error messages
        self.table = dict(table)  # name -> "module:class" in the package
        self.names = tuple(self.table)

    def get(self, name: str):
        """The class registered as ``name``; ValueError naming the allowed values otherwise."""
        if name not in self.table:
            raise ValueError(f"{self.what}={name!r}: allowed values are {', '.join(self.names)}")
        module, cls = self.table[name].split(":")
        return getattr(importlib.import_module(f".{module}", self.package), cls)

    def classes(self) -> dict:
        return {name: self.get(name) for name in self.names}

    def attribute(self, attr: str):
        """A registered class by its class name (a package's ``__getattr__``); AttributeError otherwise."""
        for name, where in self.table.items():
            if where.split(":")[1] == attr:
                return self.get(name)
        raise AttributeError(f"module {self.package!r} has no attribute {attr!r}")
