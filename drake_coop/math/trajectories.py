"""Smooth time profiles for commanded tasks, as Drake trajectories.

One family, the quintic s(τ), τ = (t − t0)/(t1 − t0), that starts at rest,

    s(0) = 0, s'(0) = 0, s''(0) = 0,   s(1) = 1, s'(1) = v̂, s''(1) = 0      (' = d/dτ),

    s(τ) = (10 − 4v̂) τ³ + (7v̂ − 15) τ⁴ + (6 − 3v̂) τ⁵,

whose end rate v̂ (dimensionless: ds/dt = v̂ / (t1 − t0) at t1) is a choice. v̂ = 0 is the
minimum-jerk profile 10τ³ − 15τ⁴ + 6τ⁵ (:func:`minimum_jerk`, the squeeze and contact ramps, and
the motion when it shall land at rest); v̂ > 0 arrives moving, the paper's touchdown
(:func:`quintic_profile`, ``task.touchdown_speed``).

Where s is monotone. s'(τ) = τ² q(τ), q(τ) = (30 − 12v̂) + (28v̂ − 60) τ + (30 − 15v̂) τ², so
s' ≥ 0 on [0, 1] exactly when q ≥ 0 there. q(1) = v̂ needs v̂ ≥ 0 and q(0) = 30 − 12v̂ needs
v̂ ≤ 5/2. Between them q has no interior minimum on [0, 1]: for 0 ≤ v̂ < 2 it is convex with its
vertex at τ* = (30 − 14v̂)/(30 − 15v̂) ≥ 1 (so q falls all the way to q(1) = v̂), at v̂ = 2 it is
the line 6 − 4τ, and for 2 < v̂ ≤ 5/2 it is concave (its minimum on [0, 1] at an end). Hence s
rises monotonically from 0 to 1 (and stays within [0, 1]) exactly for 0 ≤ v̂ ≤ 5/2
(:data:`MAX_END_RATE`); at 5/2, s' starts as τ³ instead of τ².
"""

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

#: The largest end rate v̂ for which the quintic profile is monotone (module docstring).
MAX_END_RATE = 2.5


def quintic_coefficients(end_rate: float) -> tuple[float, float, float]:
    """(a3, a4, a5) of s(τ) = a3 τ³ + a4 τ⁴ + a5 τ⁵ with the end rate v̂ = ``end_rate``."""
    return 10.0 - 4.0 * end_rate, 7.0 * end_rate - 15.0, 6.0 - 3.0 * end_rate


def quintic_profile(start_time: float, end_time: float, end_rate: float = 0.0
                    ) -> PiecewisePolynomial:
    """s(t) rising from 0 at rest at ``start_time`` to 1 at ``end_time``, arriving with the rate
    ds/dτ = ``end_rate`` (v̂, within [0, :data:`MAX_END_RATE`]) and zero acceleration
    (module docstring).

    A quintic segment (built through six samples, hence exact). Drake clamps time to the
    trajectory, so before ``start_time`` it is 0 with zero derivatives. With v̂ = 0 the quintic
    alone also holds 1 at rest after ``end_time``; with v̂ > 0 clamping would carry the end rate on
    for ever, so a constant segment holding s = 1 follows it (from ``end_time`` on, its rate 0: the
    rate steps from v̂ / (t1 − t0) just before ``end_time`` to 0 at it, as an object stopped by
    the surface it lands on).
    """
    if not end_time > start_time:
        raise ValueError(f"quintic_profile: end_time {end_time} must exceed start_time "
                         f"{start_time}")
    if not 0.0 <= end_rate <= MAX_END_RATE:
        raise ValueError(f"quintic_profile: end_rate {end_rate} must be within "
                         f"[0, {MAX_END_RATE}] (outside, s is not monotone)")
    times = np.linspace(start_time, end_time, 6)
    tau = (times - start_time) / (end_time - start_time)
    a3, a4, a5 = quintic_coefficients(end_rate)
    samples = a3 * tau**3 + a4 * tau**4 + a5 * tau**5
    profile = PiecewisePolynomial.LagrangeInterpolatingPolynomial(times, samples.reshape(1, -1))
    if end_rate != 0.0:
        profile.ConcatenateInTime(PiecewisePolynomial.ZeroOrderHold(
            [end_time, 2 * end_time - start_time], np.ones((1, 2))))
    return profile


def minimum_jerk(start_time: float, end_time: float) -> PiecewisePolynomial:
    """s(t) rising from 0 at ``start_time`` to 1 at ``end_time`` with zero rate and acceleration
    at both ends: s = 10τ³ − 15τ⁴ + 6τ⁵, τ = (t − t0)/(t1 − t0), the quintic of end rate 0
    (:func:`quintic_profile`). Before ``start_time`` it is 0, after ``end_time`` 1, and its
    derivatives vanish outside."""
    return quintic_profile(start_time, end_time, 0.0)


def quintic_between_coefficients(start_rate: float, end_rate: float
                                 ) -> tuple[float, float, float, float]:
    """(a1, a3, a4, a5) of s(τ) = a1 τ + a3 τ³ + a4 τ⁴ + a5 τ⁵ with s(0) = 0, s'(0) = v̂0 =
    ``start_rate``, s''(0) = 0, s(1) = 1, s'(1) = v̂1 = ``end_rate``, s''(1) = 0: with
    r = 1 − v̂0, q = v̂1 − v̂0, a3 = 10r − 4q, a4 = 7q − 15r, a5 = 6r − 3q (v̂0 = 0 gives
    :func:`quintic_coefficients`; v̂0 = v̂1 = 1 gives s = τ)."""
    r, q = 1.0 - start_rate, end_rate - start_rate
    return start_rate, 10.0 * r - 4.0 * q, 7.0 * q - 15.0 * r, 6.0 * r - 3.0 * q


#: The grid on which :func:`end_rate_range` checks s' >= 0.
_RATE_GRID = np.linspace(0.0, 1.0, 2001)


def end_rate_range(start_rate: float) -> tuple[float, float]:
    """The end rates v̂1 for which the quintic of :func:`quintic_between_coefficients` with
    start rate v̂0 = ``start_rate`` (>= 0) is monotone on [0, 1]: s'(τ) is affine in v̂1 at every
    τ, so the set is an interval, found on a grid of τ (empty, (inf, -inf), if none).
    ``end_rate_range(0)`` is [0, :data:`MAX_END_RATE`]."""
    if start_rate == 0.0:
        return 0.0, MAX_END_RATE
    tau = _RATE_GRID
    # s'(τ) = v̂0 + 3 a3 τ² + 4 a4 τ³ + 5 a5 τ⁴ = base(τ) + slope(τ) v̂1
    def rate(end_rate):
        a1, a3, a4, a5 = quintic_between_coefficients(start_rate, end_rate)
        return a1 + 3 * a3 * tau**2 + 4 * a4 * tau**3 + 5 * a5 * tau**4
    base = rate(0.0)
    slope = rate(1.0) - base
    low, high = 0.0, np.inf
    for b, m in zip(base, slope, strict=True):
        if m > 1e-15:
            low = max(low, -b / m)
        elif m < -1e-15:
            high = min(high, -b / m)
        elif b < -1e-12:
            return np.inf, -np.inf
    return low, high


def quintic_between(start_time: float, end_time: float, start_rate: float = 0.0,
                    end_rate: float = 0.0) -> PiecewisePolynomial:
    """s(t) from 0 at ``start_time`` to 1 at ``end_time`` leaving with the rate ds/dτ =
    ``start_rate`` and arriving with ``end_rate`` (v̂0, v̂1; zero acceleration at both ends),
    τ = (t − t0)/(t1 − t0): a quintic segment through six samples, then s = 1 held at rest. With
    v̂0 = 0 it is :func:`quintic_profile` itself."""
    if start_rate == 0.0:
        return quintic_profile(start_time, end_time, end_rate)
    if not end_time > start_time:
        raise ValueError(f"quintic_between: end_time {end_time} must exceed start_time "
                         f"{start_time}")
    low, high = end_rate_range(start_rate)
    if not low - 1e-9 <= end_rate <= high + 1e-9:
        raise ValueError(f"quintic_between: end_rate {end_rate} must be within [{low}, {high}] "
                         f"with start_rate {start_rate} (outside, s is not monotone)")
    times = np.linspace(start_time, end_time, 6)
    tau = (times - start_time) / (end_time - start_time)
    a1, a3, a4, a5 = quintic_between_coefficients(start_rate, end_rate)
    samples = a1 * tau + a3 * tau**3 + a4 * tau**4 + a5 * tau**5
    profile = PiecewisePolynomial.LagrangeInterpolatingPolynomial(times, samples.reshape(1, -1))
    profile.ConcatenateInTime(PiecewisePolynomial.ZeroOrderHold(
        [end_time, 2 * end_time - start_time], np.ones((1, 2))))
    return profile
