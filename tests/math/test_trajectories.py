"""The motion profiles: the quintic s(t) of drake_coop.math.trajectories, its boundary values and
where it is monotone (plain functions, no diagram)."""

import numpy as np
import pytest

from drake_coop.math.trajectories import (
    MAX_END_RATE,
    minimum_jerk,
    quintic_coefficients,
    quintic_profile,
)


@pytest.mark.parametrize("end_rate", [0.0, 0.5, 1.0, 2.0, MAX_END_RATE])
def test_the_quintic_starts_at_rest_and_arrives_at_its_end_rate(end_rate):
    """s(0) = s'(0) = s''(0) = 0, s(1) = 1, s'(1) = v̂, s''(1) = 0 (' = d/dτ), on [0.1, 0.6] s;
    held at 1, at rest, after the end (the rate steps to 0 at the end itself when v̂ > 0)."""
    t0, t1 = 0.1, 0.6
    duration = t1 - t0
    profile = quintic_profile(t0, t1, end_rate)
    rate, acceleration = profile.MakeDerivative(1), profile.MakeDerivative(2)
    before_end = t1 - 1e-12
    assert profile.value(t0)[0, 0] == pytest.approx(0.0, abs=1e-12)
    assert rate.value(t0)[0, 0] == pytest.approx(0.0, abs=1e-10)
    assert acceleration.value(t0)[0, 0] == pytest.approx(0.0, abs=1e-8)
    assert profile.value(before_end)[0, 0] == pytest.approx(1.0, abs=1e-10)
    assert rate.value(before_end)[0, 0] * duration == pytest.approx(end_rate, abs=1e-8)
    assert acceleration.value(before_end)[0, 0] * duration**2 == pytest.approx(0.0, abs=1e-6)
    for t in (t1, t1 + 0.3, 5.0):
        assert profile.value(t)[0, 0] == pytest.approx(1.0, abs=1e-12)
        assert rate.value(t)[0, 0] == pytest.approx(0.0, abs=1e-10)
        assert acceleration.value(t)[0, 0] == pytest.approx(0.0, abs=1e-8)
    for t in (-1.0, 0.0):
        assert profile.value(t)[0, 0] == pytest.approx(0.0, abs=1e-12)
        assert rate.value(t)[0, 0] == pytest.approx(0.0, abs=1e-10)


@pytest.mark.parametrize("end_rate", np.linspace(0.0, MAX_END_RATE, 11))
def test_the_quintic_is_monotone_in_its_allowed_range(end_rate):
    """ds/dt ≥ 0 on the whole segment for 0 ≤ v̂ ≤ 2.5, and s within [0, 1]."""
    profile = quintic_profile(0.0, 1.0, end_rate)
    tau = np.linspace(0.0, 1.0 - 1e-9, 2001)
    values = np.array([profile.value(t)[0, 0] for t in tau])
    rates = np.array([profile.MakeDerivative(1).value(t)[0, 0] for t in tau])
    assert rates.min() > -1e-9
    assert values.min() > -1e-12 and values.max() < 1.0 + 1e-12


@pytest.mark.parametrize("end_rate", [-0.01, MAX_END_RATE + 0.01])
def test_outside_the_range_the_quintic_would_turn_back_and_is_refused(end_rate):
    """Just past either end of [0, 2.5] the polynomial's rate changes sign on [0, 1] (below 0 near
    the end, beyond 2.5 near the start), so quintic_profile refuses it."""
    a3, a4, a5 = quintic_coefficients(end_rate)
    tau = np.linspace(1e-6, 1.0, 100001)
    assert np.min(3 * a3 * tau**2 + 4 * a4 * tau**3 + 5 * a5 * tau**4) < 0
    with pytest.raises(ValueError, match=r"end_rate .* must be within \[0, 2\.5\]"):
        quintic_profile(0.0, 1.0, end_rate)


def test_the_coefficients_meet_the_boundary_conditions():
    for end_rate in (0.0, 1.0, 2.5):
        a3, a4, a5 = quintic_coefficients(end_rate)
        assert a3 + a4 + a5 == pytest.approx(1.0)                    # s(1) = 1
        assert 3 * a3 + 4 * a4 + 5 * a5 == pytest.approx(end_rate)   # s'(1) = v̂
        assert 6 * a3 + 12 * a4 + 20 * a5 == pytest.approx(0.0)      # s''(1) = 0


def test_minimum_jerk_is_the_quintic_of_end_rate_zero():
    profile = minimum_jerk(0.0, 0.5)
    assert profile.get_number_of_segments() == 1
    for t in np.linspace(0.0, 0.5, 11):
        tau = t / 0.5
        assert profile.value(t)[0, 0] == pytest.approx(10 * tau**3 - 15 * tau**4 + 6 * tau**5,
                                                       abs=1e-12)
