"""The one vector layout of a task-space motion sample, shared by every stage's ports.

A *motion* is the pose, twist and acceleration of one frame at one instant — the paper's x with
its first two time derivatives (x_oc, x_od, x_id, x_ir, ...). On a port it is a 24-vector, in the
world frame and the paper's order:

    [ p (3) | R (9, row-major) | v (3) | ω (3) | a (3) | α (3) ]

p is the frame origin's position, R its rotation matrix, [v; ω] its twist and [a; α] its
acceleration (of the origin; angular acceleration). Poses are carried as R rather than a
quaternion so that loggers record exactly what the controllers use. A stage that integrates a
*follower* motion keeps its first 18 entries, [p; R; v; ω], as its state
(:data:`FOLLOWER_STATE_SIZE`), at the same places.

Kernels index these vectors with the start constants :data:`MOTION_P`, :data:`MOTION_R`,
:data:`MOTION_V`, :data:`MOTION_W`, :data:`MOTION_A`, :data:`MOTION_ALPHA` (ints, which numba
freezes as compile-time constants: ``motion[MOTION_W + i]`` is ω_i, ``motion[MOTION_R + 3 * i + j]``
is R_ij); numpy code uses the slices. (The halves of a six-vector and the conversion from Drake's
order are :mod:`drake_coop.math.spatial`'s.)
"""

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

MOTION_SIZE = 24
#: A follower's state: the first 18 entries of its motion, [p (3); R (9, row-major); v; ω].
FOLLOWER_STATE_SIZE = 18

#: The name of each entry of a follower state (``R_xy``: row x, column y of R).
FOLLOWER_STATE_NAMES = (("p_x", "p_y", "p_z")
                        + tuple(f"R_{row}{column}" for row in "xyz" for column in "xyz")
                        + ("v_x", "v_y", "v_z", "ω_x", "ω_y", "ω_z"))

#: Where each part of a motion (and of a follower state) starts: p, R (row-major), v, ω, a, α.
MOTION_P, MOTION_R, MOTION_V, MOTION_W, MOTION_A, MOTION_ALPHA = 0, 3, 12, 15, 18, 21

POSITION = slice(MOTION_P, MOTION_P + 3)
ROTATION = slice(MOTION_R, MOTION_R + 9)
TWIST = slice(MOTION_V, MOTION_V + 6)
ACCELERATION = slice(MOTION_A, MOTION_A + 6)
#: The halves of the twist and of the acceleration.
VELOCITY = slice(MOTION_V, MOTION_V + 3)
ANGULAR_VELOCITY = slice(MOTION_W, MOTION_W + 3)
LINEAR_ACCELERATION = slice(MOTION_A, MOTION_A + 3)
ANGULAR_ACCELERATION = slice(MOTION_ALPHA, MOTION_ALPHA + 3)


def pack_motion(p, R, twist, acceleration, out: np.ndarray | None = None) -> np.ndarray:
    """The 24-vector of a motion (``R`` a 3x3 array); written into ``out`` if given."""
    vector = np.empty(MOTION_SIZE) if out is None else out
    vector[POSITION] = p
    vector[ROTATION] = np.asarray(R).reshape(9)
    vector[TWIST] = twist
    vector[ACCELERATION] = acceleration
    return vector


def unpack_motion(vector: np.ndarray):
    """(p, R, twist, acceleration) views of a motion 24-vector (R as a 3x3 array)."""
    return (vector[POSITION], vector[ROTATION].reshape(3, 3), vector[TWIST],
            vector[ACCELERATION])


def motion_pose(vector: np.ndarray) -> RigidTransform:
    """The pose of a motion 24-vector as a Drake RigidTransform."""
    return RigidTransform(RotationMatrix(vector[ROTATION].reshape(3, 3)), vector[POSITION])


def rotation_matrices(samples: np.ndarray) -> np.ndarray:
    """The (N, 3, 3) rotations of logged motions, ``samples`` of shape (24, N) as logged."""
    return samples[ROTATION].T.reshape(-1, 3, 3)
