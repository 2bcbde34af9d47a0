"""Hypothesis strategies shared by the property tests."""

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialAcceleration, SpatialVelocity


def vectors(bound, size=3):
    """Arrays of ``size`` floats in [−bound, bound]."""
    return st.tuples(*[st.floats(-bound, bound)] * size).map(np.array)


@st.composite
def drake_rotations(draw):
    """Drake RotationMatrix objects from random unit quaternions."""
    q = draw(vectors(1.0, size=4))
    norm = np.linalg.norm(q)
    assume(norm > 0.1)
    w, x, y, z = q / norm
    return RotationMatrix(Quaternion(w, x, y, z))


def rotations():
    """Rotation matrices (3 x 3 arrays) from random unit quaternions."""
    return drake_rotations().map(lambda R: R.matrix())


def drake_rotation(rotation_vector):
    """exp(Λ(φ)): rotation by |φ| about φ/|φ|, from Drake's AngleAxis (I for φ = 0)."""
    rotation_vector = np.asarray(rotation_vector, dtype=float)
    angle = np.linalg.norm(rotation_vector)
    if angle == 0.0:
        return np.eye(3)
    axis = rotation_vector / angle
    axis /= np.linalg.norm(axis)  # for tiny (subnormal) angles the first division is inexact
    return RotationMatrix(AngleAxis(angle, axis)).matrix()


def poses(bound=1.0):
    """Drake RigidTransforms: random rotations, translations in [−bound, bound]³."""
    return st.builds(RigidTransform, drake_rotations(), vectors(bound))


def spatial_velocities():
    """Drake SpatialVelocity objects, ω up to 2 rad/s, v up to 1 m/s per axis."""
    return st.builds(SpatialVelocity, vectors(2.0), vectors(1.0))


def spatial_accelerations():
    """Drake SpatialAcceleration objects, up to 5 per axis."""
    return st.builds(SpatialAcceleration, vectors(5.0), vectors(5.0))
