"""The commanded contact force under a wrong environment model: the paper's cascade (Remark 1: no
contact-force feedback) against its ``adaptive`` correction, the real surface 0.3×–3× as stiff as
the controller's model (1e4 N/m)."""

import numpy as np
import pytest

from drake_coop.errors import ConfigError
from drake_coop.run import run_scenario
from drake_coop.scenario import Scenario, validate_scenario


def _run(correction: str, scale: float, touchdown_speed: float | None = None):
    scenario = Scenario()
    scenario.controller.contact_force_correction = correction
    scenario.plant.environment.stiffness = 1e4 * scale
    if touchdown_speed is not None:
        scenario.task.touchdown_speed = touchdown_speed
    return run_scenario(scenario)


@pytest.mark.parametrize("scale, touchdown_speed", [(0.3, None), (3.0, 0.0)])
def test_the_adaptive_correction_reaches_the_commanded_force_on_a_mismatched_surface(
        scale, touchdown_speed):
    """Measured (the last 50 ms): 4.995–4.997 N on 3e3 N/m at the paper's touchdown, 4.941–4.962
    N on 3e4 N/m landing at rest (minimum jerk), for 5 N; the estimate within 1e-5 of the
    surface's stiffness; the motion and squeeze figures those of the paper's run; the sampled
    loop stable at the start, the end of the motion and in contact at the end. (On 3e4 N/m at
    the paper's touchdown, see the next test.)"""
    result = _run("adaptive", scale, touchdown_speed)
    assert result.status == "met", result.summary["missed"]
    contact = result.summary["contact"]
    assert abs(contact["contact_force_min_N"] - 5.0) < 0.1
    assert abs(contact["contact_force_N"] - 5.0) < 0.1
    estimate = result.logs["environment_stiffness_estimate"][:, 0]
    assert estimate[-1] == pytest.approx(1e4 * scale, rel=1e-3)
    times = result.logs["time"]
    assert np.all(estimate[times < 0.49] == 1e4)  # nothing learnt out of contact
    for radius in ("closed_loop_spectral_radius", "closed_loop_spectral_radius_end_of_motion",
                   "closed_loop_spectral_radius_final"):
        assert result.summary[radius] < 1.0, radius


def test_on_a_stiff_surface_the_touchdown_leaves_a_slow_tail_from_above():
    """3e4 N/m under the 1e4 model, the paper's touchdown (0.1 m/s): Ŝ has learnt the surface by
    0.7 s (30000 N/m), but the impact (29 N peak) leaves the loop's slow tail from above, 5.084–
    5.103 N over the last 50 ms (measured): just outside the 2 % (landing at rest the tail comes
    from below, 4.941–4.962 N). The correction is not what is slow: the same tail follows the
    paper's own run (README, "Stability: the closed loop's modes")."""
    result = _run("adaptive", 3.0)
    estimate = result.logs["environment_stiffness_estimate"][:, 0]
    times = result.logs["time"]
    assert np.all(np.abs(estimate[times >= 0.75] - 3e4) < 0.01 * 3e4)
    contact = result.summary["contact"]
    assert 5.0 < contact["contact_force_min_N"] and contact["contact_force_N"] < 5.15


@pytest.mark.parametrize("scale, pressed", [(0.3, 1.50), (3.0, 14.96)])
def test_the_papers_cascade_presses_what_its_model_says_and_stays_stable(scale, pressed):
    """Without feedback the cascade commands f_c / S_model into the surface: the real surface
    gives S_true / S_model × 5 N (1.50 N and 14.96 N measured at the paper's touchdown; 14.8 N
    landing at rest, the slow tail then from below). Remark 2: with the model's S_env
    over-estimated (the 3e3 N/m surface) the loop stays stable; it is so here on the stiffer one
    too, since (21) uses the model alone."""
    result = _run("none", scale)
    assert result.status == "missed"
    assert "contact.contact_force" in result.summary["missed"]
    assert result.summary["contact"]["contact_force_N"] == pytest.approx(pressed, abs=0.05)
    assert result.summary["closed_loop_spectral_radius_final"] < 1.0


def test_an_unknown_correction_is_refused():
    scenario = Scenario()
    scenario.controller.contact_force_correction = "magic"
    with pytest.raises(ConfigError, match=r"controller\.contact_force_correction = 'magic': "
                                          r"must be one of none, adaptive"):
        validate_scenario(scenario)
