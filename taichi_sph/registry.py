"""A registry of named choices (kernels, integrators) whose classes load on first use.

``REGISTRY = Registry(__name__, "kernel", {"cubic_spline": "cubic_spline:CubicSpline"}, "KERNELS",
"base:Kernel")`` in a package's ``__init__``: the names are known without importing the classes'
modules (so without loading Taichi); ``REGISTRY.get(name)`` imports the one asked for, and
``__getattr__ = REGISTRY.attribute`` serves the package's class names, its base class and the
name -> class table on first use.
"""
import importlib


class Registry:
    def __init__(self, package: str, what: str, table: dict, table_name: str, base: str):
        self.package = package
        self.what = what  # the parameter's name in error messages
        self.table = dict(table)  # name -> "module:class" in the package
        self.names = tuple(self.table)
        self.table_name = table_name  # the package attribute holding {name: class}
        self.base = base  # "module:class" of the interface

    def get(self, name: str):
        """The class registered as ``name``; ValueError naming the allowed values otherwise."""
        if name not in self.table:
            raise ValueError(f"{self.what}={name!r}: allowed values are {', '.join(self.names)}")
        return self._load(self.table[name])

    def _load(self, where: str):
        module, cls = where.split(":")
        return getattr(importlib.import_module(f".{module}", self.package), cls)

    def classes(self) -> dict:
        return {name: self.get(name) for name in self.names}

    def attribute(self, attr: str):
        """A package's ``__getattr__``: the name -> class table, the base class or a registered class
        by its class name; AttributeError otherwise."""
        if attr == self.table_name:
            return self.classes()
        for where in (self.base, *self.table.values()):
            if where.split(":")[1] == attr:
                return self._load(where)
        raise AttributeError(f"module {self.package!r} has no attribute {attr!r}")
