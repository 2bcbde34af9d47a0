"""Compiled kernels: the one decorator for the per-tick numerics of every stage.

(The laws' kernels live beside their Python versions; this module holds the decorator and
:func:`store_state`, which the arm models and the sensors share.)

A control tick runs each stage's law once; written in numpy, each small 3-vector operation costs
about a microsecond of interpreter and dispatch overhead, so the laws took 30–75 µs a call and
the paper scenario ran slower than real time (the README's benchmark). The kernels decorated with
:data:`kernel` are compiled by numba to machine code on first use (and cached on disk beside the
source, so only the first run after installation pays the compilation, a few seconds), and take
a microsecond or two a call.

Conventions for a kernel: arguments are float64 numpy arrays (C-contiguous, as the stages
allocate them) and scalars; results are written into preallocated ``out`` arrays, and failures
are returned as status codes, never raised, so that the Python wrapper beside each kernel can
raise the project's named errors (:mod:`drake_coop.errors`) with the stage, the time and the
value. Every kernel is also plain Python: ``NUMBA_DISABLE_JIT=1`` runs them interpreted (slow),
which is how to step through one with a debugger.
"""

import math

import numba

#: njit with the disk cache; ``error_model="numpy"``: a division by zero gives inf/NaN (which the
#: stages' finiteness checks report) instead of raising inside compiled code.
kernel = numba.njit(cache=True, nogil=True, error_model="numpy")


#: :func:`store_state`'s results.
NOT_FINITE, UNCHANGED, VELOCITIES_CHANGED, POSITIONS_CHANGED = -1, 0, 1, 2


@kernel
def store_state(stored, q, v):
    """Copy q (and v, unless empty) into ``stored`` = [q; v]; say what changed, or NOT_FINITE
    (then nothing is copied).

    Stages that query a model of the plant at a state set it only when it changed, so as to keep
    Drake's cached kinematics, and must refuse NaN, which Drake would abort the process on.
    """
    n = q.shape[0]
    for value in q:
        if not math.isfinite(value):
            return NOT_FINITE
    for value in v:
        if not math.isfinite(value):
            return NOT_FINITE
    change = UNCHANGED
    for i in range(n):
        if stored[i] != q[i]:
            change = POSITIONS_CHANGED
            stored[i] = q[i]
    for i in range(v.shape[0]):
        if stored[n + i] != v[i]:
            if change == UNCHANGED:
                change = VELOCITIES_CHANGED
            stored[n + i] = v[i]
    return change
