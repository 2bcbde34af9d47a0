"""Test oracles: literal implementations of the paper's formulas, independent of the package's.

The package keeps one implementation of each law (compiled where it runs per tick); tests check
it against these, written as the paper prints them.
"""

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix


def orientation_error_oracle(R, R_ref) -> np.ndarray:
    """ξ of eq. (8), literally: ½ (n × n_r + s × s_r + a × a_r), with R = [n s a] and
    R_ref = [n_r s_r a_r]."""
    return 0.5 * sum(np.cross(R[:, k], R_ref[:, k]) for k in range(3))


def ball_rotations(ball_state: np.ndarray) -> np.ndarray:
    """R_WO (N, 3, 3) of logged ball states [quaternion wxyz; p; ω; v] (Drake's order)."""
    return np.array([RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()
                     for q in ball_state[:, :4]])
