"""The closed loop's modes, measured from its one-period map, against the modes the gains design:
the motion error dynamics (10), the internal impedance (23)–(24), the external impedance (21)."""

import numpy as np
import pytest

from drake_coop.config.scenario import Scenario
from drake_coop.diagrams.controllers import lookup
from drake_coop.diagrams.controllers.base import DesignedMode
from drake_coop.stability.holds import closed_loop_poles
from drake_coop.stability.multipliers import find_mode, pole_pairs


def test_pole_pairs_recover_a_pair_and_a_split_double_pole():
    omega, zeta = 26.458, 0.567
    s = -zeta * omega + 1j * omega * np.sqrt(1 - zeta**2)
    poles = np.array([s, s.conjugate(), -26.753, -38.105])
    pairs = pole_pairs(poles)
    assert any(abs(f - omega) < 1e-9 and abs(z - zeta) < 1e-9 for f, z, _ in pairs)
    mode = find_mode(poles, DesignedMode("external", 31.42, 1.0))
    assert mode.frequency == pytest.approx(np.sqrt(26.753 * 38.105))
    assert mode.damping_ratio == pytest.approx((26.753 + 38.105) / (2 * mode.frequency))


@pytest.fixture(scope="module")
def initial_poles():
    return closed_loop_poles(Scenario())


def test_every_designed_mode_is_found_within_5_percent(initial_poles):
    """At the paper's initial hold (measured): the motion error 26.66–26.98 rad/s, ζ 0.560–0.568
    for √700 = 26.46, 0.567; the internal impedance two real poles 9.08 and 11.12 rad/s (ω 10.05,
    ζ 1.005 for 10, 1); the external impedance 26.75 and 38.11 rad/s (ω 31.93, ζ 1.016 for
    31.42, 1.00: the sampled semi-implicit step of (16) splits its double pole)."""
    config = Scenario().controller
    modes = lookup(config).designed_modes(config)
    assert {mode.name for mode in modes} == {"motion error (10)",
                                             "internal impedance (23)-(24)",
                                             "external impedance (21)"}
    for designed in modes:
        measured = find_mode(initial_poles, designed)
        frequency_error, damping_error = measured.relative_errors()
        assert frequency_error < 0.05 and damping_error < 0.05, measured


def test_out_of_contact_the_normal_direction_follows_eq_21_too(initial_poles):
    """The external impedance's difference (20) is two-sided, so at the initial hold (5 cm above
    the surface) all six directions of (16), the normal one included, are (21): each of its two
    sampled real poles (26.75 and 38.11 rad/s, measured) six times over. With a one-sided model
    the normal direction ran with S_o = 1e4 + 98.7 against D_o = 0.1 instead (318 rad/s
    designed, 325 measured, ζ ≈ 0.11): no such mode is left below the grasp's sensors, which
    ring at 0.47–1.8 krad/s."""
    external = find_mode(initial_poles, DesignedMode("external", 31.42, 1.0))
    for pole in external.poles:
        assert np.sum(np.abs(initial_poles - pole) < 1e-3 * abs(pole)) == 6, pole
    oscillating = initial_poles[np.abs(initial_poles.imag) > 1.0]
    assert not np.any((np.abs(oscillating) > 100.0) & (np.abs(oscillating) < 450.0))
    assert max(abs(initial_poles)) > 400.0
