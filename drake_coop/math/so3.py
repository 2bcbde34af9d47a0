"""Angle/axis orientation error on SO(3), and the 3-vector kernels of the per-tick laws.

Heck et al. (2013), Sec. III, write the orientation part of the tracking
error and of the control input (7) with the angle/axis quantities ξ of
eq. (8), L of eq. (9) and dL/dt. This module holds

* ``skew``                 Λ(z), the cross-product matrix (used in (2), (9));
* ``orientation_error``    ξ, eq. (8) (and ξ̃ of eq. (13)), on numpy arrays: the metrics of
  a run's logs (:mod:`drake_coop.results`) use it;
* ``cross3``, ``rotate``, ``rotate_transposed``, ``rotate_by_motion``: the compiled 3-vector
  algebra the per-tick kernels are written in (:mod:`drake_coop.math.jit`).

L and dL/dt exist only inside the one kernel that uses them,
:func:`drake_coop.math.impedance.follower_law`, in the closed forms below (the literal forms of
eqs. (8), (9) are the tests' oracles, ``tests/oracles.py``).

Conventions: every vector is expressed in the world frame, and a rotation
matrix R = [n s a] has columns n, s, a (its frame's x, y, z axes in world).
Angular velocities are world-frame, so Ṙ = Λ(ω) R, i.e. ṅ = ω × n etc.

The paper's cross-product sums have closed forms in Q = R_ref Rᵀ, the
rotation that carries R onto R_ref, measured in world (R_ref = Q R). Write
Q = Rot(k, θ) with θ ∈ [0, π]. From a × b = vee(b aᵀ − a bᵀ) and
Λ(a) Λ(b) = b aᵀ − (aᵀb) I:

    ξ = ½ vee(Q − Qᵀ) = sin(θ) k,
    L = ½ (tr(Q) I − Qᵀ),
    dξ/dt = Lᵀ ω_ref − L ω,
    dL/dt = ½ (tr(Q̇) I − Q̇ᵀ),   Q̇ = Λ(ω_ref) Q − Q Λ(ω).

The third identity is what eq. (7) needs: the paper prints K_v ξ there, but
the damping term must act on dξ/dt. Since Q is normal, so is L, and its
singular values are cos θ, cos(θ/2), cos(θ/2); det(L) = ½ cos θ (1 + cos θ),
so L is regular exactly for θ < π/2, cos θ = (tr(Q) − 1) / 2. (The paper's
condition nᵀn_r, sᵀs_r, aᵀa_r > 0 after eq. (9) follows from θ < π/2 but does
not imply it: for θ = π/2 about (1, 1, 1)/√3 all three products are 1/3 while
L is singular; the stages test θ itself,
:data:`drake_coop.math.impedance.MAX_ORIENTATION_ERROR_DEG`.)
"""

import numpy as np

from drake_coop.math.jit import kernel
from drake_coop.math.signals import MOTION_R


def skew(z):
    """Return the skew-symmetric cross-product matrix Λ(z), so Λ(a) b = a × b.

    Λ(z) is the paper's notation for the skew-symmetric matrix of a vector
    (Sec. II-A, eq. (2)); Λ(z)ᵀ = −Λ(z).

    Args:
        z: 3-vector.

    Returns:
        (3, 3) float64 array.
    """
    x, y, w = z
    matrix = np.zeros((3, 3))
    matrix[0, 1] = -w
    matrix[0, 2] = y
    matrix[1, 0] = w
    matrix[1, 2] = -x
    matrix[2, 0] = -y
    matrix[2, 1] = x
    return matrix


def orientation_error(R, R_ref):
    """Return the angle/axis orientation error ξ of R_ref relative to R, eq. (8).

    ξ = ½ (n × n_r + s × s_r + a × a_r), with R = [n s a] the actual and
    R_ref = [n_r s_r a_r] the reference orientation. Equivalently
    ξ = sin(θ) k, where R_ref Rᵀ = Rot(k, θ), θ ∈ [0, π], is the rotation,
    expressed in world, that carries R onto R_ref. ξ vanishes both for
    θ = 0 and θ = π, so it is a usable error only for θ < π/2.

    Args:
        R: (3, 3) actual rotation matrix.
        R_ref: (3, 3) reference rotation matrix.

    Returns:
        (3,) float64 array ξ.
    """
    Q = R_ref @ R.T
    return 0.5 * np.array([Q[2, 1] - Q[1, 2], Q[0, 2] - Q[2, 0], Q[1, 0] - Q[0, 1]])


@kernel
def cross3(a, b):
    """a × b of two 3-vectors (compiled, for the per-tick kernels; np.cross costs ~10 µs)."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@kernel
def rotate(R, v):
    """R v for a 3 x 3 R and a 3-vector v (compiled)."""
    out = np.empty(3)
    for i in range(3):
        out[i] = R[i, 0] * v[0] + R[i, 1] * v[1] + R[i, 2] * v[2]
    return out


@kernel
def rotate_transposed(R, v):
    """Rᵀ v for a 3 x 3 R and a 3-vector v (compiled)."""
    out = np.empty(3)
    for j in range(3):
        out[j] = R[0, j] * v[0] + R[1, j] * v[1] + R[2, j] * v[2]
    return out


@kernel
def rotate_by_motion(motion, v):
    """R v for the rotation R of a motion 24-vector (:mod:`drake_coop.math.signals`; compiled)."""
    out = np.empty(3)
    for i in range(3):
        row = MOTION_R + 3 * i  # R is row-major
        out[i] = motion[row] * v[0] + motion[row + 1] * v[1] + motion[row + 2] * v[2]
    return out
