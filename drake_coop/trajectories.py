"""Smooth time profiles for commanded tasks, as Drake trajectories."""

import numpy as np
from pydrake.trajectories import PiecewisePolynomial


def minimum_jerk(start_time: float, end_time: float) -> PiecewisePolynomial:
    """s(t) rising from 0 at ``start_time`` to 1 at ``end_time`` with zero rate and acceleration
    at both ends: s = 10τ³ − 15τ⁴ + 6τ⁵, τ = (t − t0)/(t1 − t0).

    A one-segment quintic PiecewisePolynomial (built through six samples, hence exact). Drake
    clamps time to the segment, so before ``start_time`` it is 0, after ``end_time`` 1, and its
    derivatives vanish outside.
    """
    if not end_time > start_time:
        raise ValueError(f"minimum_jerk: end_time {end_time} must exceed start_time {start_time}")
    times = np.linspace(start_time, end_time, 6)
    tau = (times - start_time) / (end_time - start_time)
    samples = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    return PiecewisePolynomial.LagrangeInterpolatingPolynomial(times, samples.reshape(1, -1))
