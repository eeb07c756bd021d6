"""One Taichi runtime for the whole test session (a second ti.init would invalidate fields).

Arch and precision come from TAICHI_SPH_ARCH / TAICHI_SPH_PRECISION (default cpu, f64).
Under pytest-xdist (the README's ``-n auto``) each worker process gets its share of the cores
for its kernels and for the runs it starts in subprocesses (``TI_CPU_MAX_NUM_THREADS``), so the
workers compile in parallel without oversubscribing the machine while kernels run.
"""
import os

import pytest

_workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
if _workers > 1:
    os.environ.setdefault("TI_CPU_MAX_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // _workers)))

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
