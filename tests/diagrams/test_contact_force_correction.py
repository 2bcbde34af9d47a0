"""The commanded contact force under a wrong environment model: the paper's cascade (Remark 1: no
contact-force feedback) against its ``adaptive`` correction, the real surface 0.3×–3× as stiff as
the controller's model (1e4 N/m)."""

import numpy as np
import pytest

from drake_coop.config.scenario import Scenario, validate_scenario
from drake_coop.errors import ConfigError
from drake_coop.run import run_scenario


def _run(correction: str, scale: float):
    scenario = Scenario()
    scenario.controller.contact_force_correction = correction
    scenario.plant.environment.stiffness = 1e4 * scale
    return run_scenario(scenario)


@pytest.mark.parametrize("scale", [0.3, 3.0])
def test_the_adaptive_correction_reaches_the_commanded_force_on_a_mismatched_surface(scale):
    """Measured (the last 50 ms, the paper's touchdown): 4.999–5.000 N on 3e3 N/m, 4.995–5.003 N
    on 3e4 N/m, for 5 N; the estimate within 1e-3 of the surface's stiffness; the sampled loop
    stable at the start, the end of the motion and in contact at the end. (Before the grasp
    compliance compensation moved behind the internal impedance, the 3e4 N/m run missed by its
    slow tail: 5.084–5.103 N at this touchdown, 4.941–4.962 N landing at rest.)"""
    result = _run("adaptive", scale)
    assert result.status == "met", result.summary["missed"]
    contact = result.summary["contact"]
    assert abs(contact["contact_force_min_N"] - 5.0) < 0.02
    assert abs(contact["contact_force_N"] - 5.0) < 0.02
    estimate = result.logs["environment_stiffness_estimate"][:, 0]
    assert estimate[-1] == pytest.approx(1e4 * scale, rel=1e-3)
    times = result.logs["time"]
    assert np.all(estimate[times < 0.49] == 1e4)  # nothing learnt out of contact
    for radius in ("closed_loop_spectral_radius", "closed_loop_spectral_radius_end_of_motion",
                   "closed_loop_spectral_radius_final"):
        assert result.summary[radius] < 1.0, radius


@pytest.mark.parametrize("scale, pressed", [(0.3, 1.50), (3.0, 15.00)])
def test_the_papers_cascade_presses_what_its_model_says_and_stays_stable(scale, pressed):
    """Without feedback the cascade commands f_c / S_model into the surface: the real surface
    gives S_true / S_model × 5 N (1.50 N and 15.00 N measured at the paper's touchdown). Remark
    2: with the model's S_env over-estimated (the 3e3 N/m surface) the loop stays stable; it is
    so here on the stiffer one too, since (21) uses the model alone."""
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
