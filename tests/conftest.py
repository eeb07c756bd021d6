"""One Taichi runtime for the whole test session (a second ti.init would invalidate fields).

Arch and precision come from TAICHI_SPH_ARCH / TAICHI_SPH_PRECISION (default cpu, f64).
"""
import pytest

from taichi_sph import backend


@pytest.fixture(scope="session", autouse=True)
def taichi_runtime():
    return backend.init()


@pytest.fixture(scope="session")
def load_tool():
    """Import a script of tools/ as a module: ``load_tool("plot_eos")``."""
    import importlib.util
    from pathlib import Path

    def load(name):
        path = Path(__file__).resolve().parents[1] / "tools" / f"{name}.py"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load
