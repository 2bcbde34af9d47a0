"""The one place that knows both orders of a spatial vector: Drake's [ω; v] and the paper's [v; ω].

The paper (and every port of this package) orders a six-vector translational part first: a twist
is [v; ω], an acceleration [a; α], a wrench [f; μ], and a Jacobian's rows are [v; ω]. Drake orders
the same quantities rotational part first: ``SpatialVelocity`` [ω; v], ``SpatialAcceleration``
[α; a], ``SpatialForce`` [τ; f], and the rows of ``CalcJacobianSpatialVelocity`` and the
coefficients of ``CalcBiasSpatialAcceleration`` [ω; v]. So do the plant's generalized forces of a
free body (the ball's contact wrench, [τ; f]) and the velocity half of its state.

This module names the halves of both orders and the layout of a free body's state, and converts
between the orders, in compiled kernels (:mod:`drake_coop.math.jit`) that the per-tick kernels call
and the Python code around them uses too. Every other module indexes a six-vector with these
constants, or converts with these kernels, never with literal ``[0:3]`` / ``[3:6]``.

The two halves, as start indices (ints: numba freezes module-level ints as compile-time
constants) and as slices (numba accepts module-level slices too; numpy code reads them better):

* paper order: :data:`LIN` (v, a or f) and :data:`ANG` (ω, α or μ); slices :data:`LINEAR`,
  :data:`ANGULAR`;
* Drake's order: :data:`DRAKE_ANG` (ω, α or τ) and :data:`DRAKE_LIN` (v, a or f); slices
  :data:`DRAKE_ANGULAR`, :data:`DRAKE_LINEAR`.

A free body's state in Drake (the ball's, 13): [quaternion wxyz (4); p (3); ω (3); v (3)], the
world-frame pose then the world-frame spatial velocity, rotational part first:
:data:`BALL_Q`, :data:`BALL_P`, :data:`BALL_W`, :data:`BALL_V` and the slices
:data:`BALL_QUATERNION`, :data:`BALL_POSITION`, :data:`BALL_ANGULAR_VELOCITY`,
:data:`BALL_VELOCITY`.
"""

import numpy as np

from drake_coop.math.jit import kernel

#: The size of a spatial vector (twist, acceleration, wrench), in either order.
SPATIAL_SIZE = 6

#: Paper order [v; ω], [a; α], [f; μ]: where the translational and the rotational half start.
LIN, ANG = 0, 3
#: The halves of a paper-order six-vector, as slices.
LINEAR, ANGULAR = slice(LIN, LIN + 3), slice(ANG, ANG + 3)

#: Drake's order [ω; v], [α; a], [τ; f]: where the rotational and the translational half start.
DRAKE_ANG, DRAKE_LIN = 0, 3
#: The halves of a Drake-order six-vector, as slices.
DRAKE_ANGULAR, DRAKE_LINEAR = slice(DRAKE_ANG, DRAKE_ANG + 3), slice(DRAKE_LIN, DRAKE_LIN + 3)

#: A free body's state in Drake: [quaternion wxyz (4); p (3); ω (3); v (3)], world frame.
BALL_STATE_SIZE = 13
#: Where the quaternion, the position, the angular and the translational velocity start.
BALL_Q, BALL_P, BALL_W, BALL_V = 0, 4, 7, 10
BALL_QUATERNION = slice(BALL_Q, BALL_Q + 4)
BALL_POSITION = slice(BALL_P, BALL_P + 3)
BALL_ANGULAR_VELOCITY = slice(BALL_W, BALL_W + 3)
BALL_VELOCITY = slice(BALL_V, BALL_V + 3)


@kernel
def paper_from_drake(drake, out):
    """``out`` (6) = the paper-order [v; ω] of a Drake-order [ω; v] (any spatial vector: a
    velocity, an acceleration [α; a] or a force [τ; f]). ``out`` must not alias ``drake``."""
    for i in range(3):
        out[LIN + i] = drake[DRAKE_LIN + i]
        out[ANG + i] = drake[DRAKE_ANG + i]


@kernel
def drake_from_paper(paper, out):
    """``out`` (6) = the Drake-order [ω; v] of a paper-order [v; ω] (the inverse of
    :func:`paper_from_drake`). ``out`` must not alias ``paper``."""
    for i in range(3):
        out[DRAKE_LIN + i] = paper[LIN + i]
        out[DRAKE_ANG + i] = paper[ANG + i]


@kernel
def jacobian_paper_from_drake(J, out):
    """``out`` (6 x n) = the Jacobian of ``J`` (6 x n, rows [ω; v], Drake's) with its rows in the
    paper's order [v; ω]. ``out`` must not alias ``J``."""
    for j in range(J.shape[1]):
        for i in range(3):
            out[LIN + i, j] = J[DRAKE_LIN + i, j]
            out[ANG + i, j] = J[DRAKE_ANG + i, j]


def to_paper(drake) -> np.ndarray:
    """The paper-order [v; ω] (6,) of Drake-order coefficients [ω; v] (e.g. ``get_coeffs()``)."""
    out = np.empty(SPATIAL_SIZE)
    paper_from_drake(np.asarray(drake, dtype=np.float64), out)
    return out


def to_drake(paper) -> np.ndarray:
    """The Drake-order coefficients [ω; v] (6,) of a paper-order [v; ω]."""
    out = np.empty(SPATIAL_SIZE)
    drake_from_paper(np.asarray(paper, dtype=np.float64), out)
    return out


def jacobian_to_paper(J) -> np.ndarray:
    """The 6 x n Jacobian with rows [v; ω] of Drake's 6 x n with rows [ω; v], in ``J``'s memory
    order (Drake's is Fortran order; the products downstream then round as they always did)."""
    J = np.asarray(J, dtype=np.float64)
    out = np.empty_like(J)
    jacobian_paper_from_drake(J, out)
    return out


def normal_contact_force(normal, contact_wrench) -> np.ndarray:
    """f = n · f_ball (N): how hard the ball presses on the surface of normal n, from the contact
    wrench on the ball ([τ; f], Drake's order; one (6,) or a log (N, 6))."""
    return np.asarray(contact_wrench)[..., DRAKE_LINEAR] @ np.asarray(normal)


def commanded_normal_force(normal, commanded_contact_wrench) -> np.ndarray:
    """f_c = −n · f_ext,c (N), from h_ext,c = [f; μ] the object shall exert on the environment
    (it points into the surface; one (6,) or a log (N, 6))."""
    return -(np.asarray(commanded_contact_wrench)[..., LINEAR] @ np.asarray(normal))
