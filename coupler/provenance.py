"""What produced a result: the versions a run records in its output file and that
``coupler --version`` prints (code, Python, NumPy, Numba and its thread count, h5py)."""
from __future__ import annotations

import platform

from . import __version__


def versions() -> dict[str, str | int]:
    """Version strings of the code and the libraries it computes with; Numba's thread count."""
    import h5py
    import numba
    import numpy
    return {"code_version": __version__, "python": platform.python_version(), "numpy": numpy.__version__,
            "numba": numba.__version__, "numba_threads": int(numba.get_num_threads()), "h5py": h5py.__version__}


def version_text() -> str:
    """The ``--version`` line, with the DEM backends usable here."""
    from .dem import available_backends
    v = versions()
    return (f"coupler {v['code_version']} (Python {v['python']}, NumPy {v['numpy']}, Numba {v['numba']} with "
            f"{v['numba_threads']} threads, h5py {v['h5py']}; DEM backends: {', '.join(available_backends())})")
