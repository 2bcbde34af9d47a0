"""The checks every config section's validation is made of: each raises ConfigError naming the
field by its dotted path, its value and the allowed range."""

import math

import numpy as np
from pydrake.common import schema
from pydrake.math import RigidTransform

from drake_coop.config.messages import show
from drake_coop.errors import ConfigError


def require_positive(field: str, value) -> None:
    """A finite number > 0; ConfigError naming ``field`` otherwise."""
    if not is_number(value) or not math.isfinite(value) or value <= 0:
        raise ConfigError(f"{field} = {show(value)}: must be a finite number > 0")


def require_nonnegative(field: str, value) -> None:
    """A finite number >= 0; ConfigError naming ``field`` otherwise."""
    if not is_number(value) or not math.isfinite(value) or value < 0:
        raise ConfigError(f"{field} = {show(value)}: must be a finite number >= 0")


def is_number(value) -> bool:
    """A real number (not a bool)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def is_finite_number(value) -> bool:
    """A real, finite number (not a bool)."""
    return is_number(value) and math.isfinite(value)


def require_vector(field: str, value, size: int) -> np.ndarray:
    """``size`` finite numbers, as an array; ConfigError naming ``field`` otherwise."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ConfigError(f"{field} = {show(value)}: must be {size} finite numbers")
    return array


def require_world_pose(field: str, pose: schema.Transform) -> RigidTransform:
    """A fixed, finite pose in the world frame, as a RigidTransform; ConfigError naming
    ``field`` otherwise."""
    if pose.base_frame not in (None, "", "world"):
        raise ConfigError(f"{field}.base_frame = {show(pose.base_frame)}: only 'world' is "
                          f"supported")
    try:
        if not pose.IsDeterministic():
            raise ConfigError(f"{field}: must be a fixed pose, not a random distribution")
        require_vector(f"{field}.translation", pose.translation, 3)
        rotation = pose.rotation.value
        for name, size in (("deg", 3), ("angle_deg", None), ("axis", 3)):
            if hasattr(rotation, name):  # Rpy: deg; AngleAxis: angle_deg, axis
                value = getattr(rotation, name)
                if size is None:
                    require_vector(f"{field}.rotation.{name}", [value], 1)
                else:
                    require_vector(f"{field}.rotation.{name}", value, size)
        X = pose.GetDeterministicValue()
    except RuntimeError as error:
        raise ConfigError(f"{field}: {error}") from error
    if not np.all(np.isfinite(X.GetAsMatrix4())):
        raise ConfigError(f"{field}: translation and rotation must be finite")
    return X


def require_count(field: str, value, low: int, high: int) -> None:
    """A whole number within [low, high]; ConfigError naming ``field`` otherwise."""
    if not (isinstance(value, int) and not isinstance(value, bool) and low <= value <= high):
        raise ConfigError(f"{field} = {show(value)}: must be a whole number within "
                          f"[{low}, {high}]")
