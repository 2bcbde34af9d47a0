"""Compiled kernels: the one decorator for the per-tick numerics of every stage.

(Each kernel lives in the module of its concept, beside the Python function that wraps it for
users and tests, e.g. ``impedance.follower_law`` beside ``follower_acceleration``; this module
holds the decorator.)

A control tick runs each stage's law once; written in numpy, each small 3-vector operation costs
about a microsecond of interpreter and dispatch overhead, so the laws took 30–75 µs a call and
the paper scenario ran slower than real time (docs/benchmarks.md). The kernels decorated with
:data:`kernel` are compiled by numba to machine code on first use (and cached on disk beside the
sources, so only the first run after installing or changing the package pays the compilation,
about 10 s), and take a microsecond or two a call.

Conventions for a kernel: arguments are float64 numpy arrays and scalars; results are written
into preallocated ``out`` arrays, and failures are returned as status codes, never raised, so
that the Python code beside each kernel can raise the project's named errors
(:mod:`drake_coop.errors`) with the stage, the time and the value. Every kernel is also plain
Python: ``NUMBA_DISABLE_JIT=1`` runs them interpreted (slow), which is how to step through one
with a debugger.
"""

import hashlib
from pathlib import Path

import numba
import numpy as np


def _drop_stale_cache() -> None:
    """Delete the package's cached kernels if any of its sources changed since they were cached.

    numba keys a cached kernel by its own source file only: a kernel that calls a kernel of
    another module (``follower_law`` calls ``so3.cross3``), or uses another module's constant,
    would keep running the old machine code after that module changed. So the cache is kept
    only while a hash of all of the package's sources is the one it was built with. (This covers
    numba's cache in the package's ``__pycache__`` folders, where it goes whenever they are
    writable, as in a virtual environment.)
    """
    package = Path(__file__).resolve().parents[1]  # drake_coop/
    digest = hashlib.sha256()
    for source in sorted(package.rglob("*.py")):
        digest.update(source.relative_to(package).as_posix().encode())
        digest.update(source.read_bytes())
    stamp = package / "__pycache__" / "numba_sources.sha256"
    try:
        if stamp.read_text() == digest.hexdigest():
            return
    except OSError:  # no stamp yet
        pass
    try:
        for pattern in ("*.nbi", "*.nbc"):
            for cached in package.rglob(f"__pycache__/{pattern}"):
                cached.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:  # a read-only installation: numba caches elsewhere, by file
        pass


_drop_stale_cache()

#: njit with the disk cache; ``error_model="numpy"``: a division by zero gives inf/NaN (which the
#: stages' finiteness checks report) instead of raising inside compiled code.
kernel = numba.njit(cache=True, nogil=True, error_model="numpy")


def as_vector(x) -> np.ndarray:
    """``x`` as a kernel takes a vector: contiguous float64, flat (no copy if it already is)."""
    return np.ascontiguousarray(x, dtype=np.float64).reshape(-1)


def as_matrix(x) -> np.ndarray:
    """``x`` as a kernel takes a matrix: contiguous float64 (no copy if it already is)."""
    return np.ascontiguousarray(x, dtype=np.float64)
