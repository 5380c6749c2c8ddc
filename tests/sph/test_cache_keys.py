"""Numba's cache checks only the file a kernel is defined in: every module whose compiled
functions or constants another module's kernels compile in must key the cache
(sph._numba.SHARED_KERNEL_SOURCES), or an edit of it would leave stale machine code."""
import ast
import importlib
import importlib.util
from pathlib import Path

from numba.core.registry import CPUDispatcher

import sph._numba

REPO = Path(__file__).resolve().parents[2]


def modules():
    for package in ("sph", "coupler"):
        for path in sorted((REPO / package).rglob("*.py")):
            if "__pycache__" in path.parts:
                continue
            yield ".".join(path.relative_to(REPO).with_suffix("").parts), path


def test_every_module_compiled_into_another_keys_the_cache():
    shared = set()
    for name, path in modules():
        module = importlib.import_module(name)
        if not any(isinstance(v, CPUDispatcher) and v.__module__ == name for v in vars(module).values()):
            continue  # no kernels of its own
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom):
                continue
            source = importlib.util.resolve_name("." * node.level + (node.module or ""), module.__package__)
            if not source.startswith(("sph", "coupler")) or source == name:
                continue
            src = importlib.import_module(source)
            for alias in node.names:
                value = getattr(src, alias.name, None)
                if isinstance(value, (CPUDispatcher, int, float)) and not isinstance(value, bool):
                    shared.add(src.__name__ if not isinstance(value, CPUDispatcher) else value.__module__)
    assert shared, "the scan found no shared kernels: it is not looking"
    import coupler._numba
    files = {Path(importlib.import_module(m).__file__).name for m in shared if m.startswith("sph.")}
    mine = {Path(importlib.import_module(m).__file__).name for m in shared if m.startswith("coupler.")}
    assert files <= set(sph._numba.SHARED_KERNEL_SOURCES), files - set(sph._numba.SHARED_KERNEL_SOURCES)
    assert mine <= set(coupler._numba.SHARED_KERNEL_SOURCES), mine - set(coupler._numba.SHARED_KERNEL_SOURCES)
    assert {"pair_terms.py", "eos.py", "cells.py"} <= files


def test_cache_directory_follows_the_shared_sources():
    """sph's kernels are keyed by sph's shared sources; once the coupler is imported, the
    coupler's kernels by those and the coupler's own."""
    import numba
    import coupler._numba
    assert numba.config.CACHE_DIR == coupler._numba._coupler_cache_dir()
    assert numba.config.CACHE_DIR != sph._numba._kernel_cache_dir()
    assert Path(numba.config.CACHE_DIR).name.startswith("kernels-")
    assert Path(sph._numba._kernel_cache_dir()).name.startswith("kernels-")
