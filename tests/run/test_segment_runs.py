"""Tasks of segments run under the cascade: the paper's task in segment form is the flat form's
run sample for sample; a slide under force keeps the normal force and the path; a lift-off leaves
the object free; the verdicts are per segment and know which samples are in contact."""

import copy

import numpy as np
import pytest
from scenarios import as_segments, exact_quick

from drake_coop.config.plant import discrete_formulation
from drake_coop.config.scenario import load_scenario
from drake_coop.io.figures import figure_4
from drake_coop.math.spatial import BALL_POSITION
from drake_coop.results import (
    ACCEPTANCE,
    commanded_normal_force,
    contact_friction_force,
    contact_normal_force,
    missed_commands,
    object_errors,
    segment_verdicts,
    segment_windows,
    tangential_errors,
)
from drake_coop.run import run_scenario

#: Down onto the surface, press 5 N, slide 2 cm along x_w pressing, let go, lift off.
SLIDE_AND_LIFT = """\
base: paper
task:
  segments:
  - name: approach
    duration: 0.125
    position: [0.35, 0.0, 0.5]
    squeeze: {force: 10.0, ramp: 0.0625}
  - name: press
    duration: 0.4
    contact: {force: 5.0, ramp: 0.1}
  - name: slide
    duration: 0.2
    position: [0.37, 0.0, 0.5]
  - name: release
    duration: 0.15
    contact: {force: 0.0, ramp: 0.1}
  - name: lift
    duration: 0.1
    position: [0.37, 0.0, 0.52]
simulation:
  duration: 0.975
  path_checks: 0
"""


@pytest.fixture(scope="module")
def slide_and_lift():
    return run_scenario(load_scenario(SLIDE_AND_LIFT))


def _segments(result) -> dict:
    return {segment["name"]: segment for segment in result.summary["segments"]}


def _window(result, name: str) -> np.ndarray:
    t = result.logs["time"]
    for segment, start, end in segment_windows(result.scenario):
        if segment.name == name:
            return (t >= start - 1e-9) & (t <= end + 1e-9)
    raise KeyError(name)


def test_the_paper_task_in_segment_form_gives_the_flat_forms_logs():
    flat = exact_quick()
    segmented = as_segments(flat)
    assert segmented.task.segments and not flat.task.segments
    old, new = run_scenario(flat), run_scenario(segmented)
    assert old.logs.keys() == new.logs.keys()
    for name, log in old.logs.items():
        assert np.array_equal(log, new.logs[name]), name
    # the two phases and the two segments are judged over the same windows, to the same figures
    judged = _segments(new)
    for phase, segment in (("free", "approach"), ("contact", "press")):
        figures = dict(judged[segment]["figures"])
        expected = dict(old.summary[phase])
        for summary in (figures, expected):
            summary.pop("verdicts"), summary.pop("unreached_commands")
        for key in ("contact_samples", "samples"):
            figures.pop(key)
        assert figures == expected, phase
    assert [name.split(".")[-1] for name in new.summary["missed"]] == \
        [name.split(".")[-1] for name in old.summary["missed"]]


def test_a_slide_keeps_the_normal_force_and_the_path(slide_and_lift):
    result = slide_and_lift
    slide = _segments(result)["slide"]
    assert slide["slides"] and slide["kind"] == "contact"
    window = _window(result, "slide")
    t = result.logs["time"][window]
    assert t[0] == pytest.approx(0.525, abs=1e-9) and t[-1] == pytest.approx(0.725, abs=1e-9)
    actual = contact_normal_force(result.scenario, result.logs)[window]
    commanded = commanded_normal_force(result.scenario, result.logs)[window]
    assert np.all(commanded == pytest.approx(5.0, abs=1e-12))
    assert np.all(np.abs(actual - commanded) < 0.02 * commanded)  # every sample of the slide
    position_error, _ = object_errors(result.scenario, result.logs)
    tangential = np.linalg.norm(tangential_errors(result.scenario, position_error)[window], axis=1)
    assert tangential.max() < 1e-3
    # the commanded path does move 2 cm along the surface in the meantime
    motion = result.logs["commanded_motion"][window]
    assert motion[-1, 0] - motion[0, 0] == pytest.approx(0.02, abs=1e-9)
    figures = slide["figures"]
    assert figures["tangential_position_error_m"] == pytest.approx(tangential.max())
    assert figures["verdicts"]["tangential_position"] and figures["verdicts"]["contact_force"]
    assert figures["verdicts"]["met"]


def test_a_lift_off_leaves_the_object_free(slide_and_lift):
    result = slide_and_lift
    judged = _segments(result)
    t = result.logs["time"]
    lift = t >= 0.875 - 1e-9
    # the commanded contact force is zero before the object leaves the surface, and after
    commanded = commanded_normal_force(result.scenario, result.logs)
    assert np.all(commanded[lift] == 0.0)
    assert commanded[(t > 0.325) & (t < 0.725)].min() == pytest.approx(5.0, abs=1e-12)
    # the object ends free: off the surface, no contact force
    actual = contact_normal_force(result.scenario, result.logs)
    assert actual[-10:].max() == 0.0
    bottom = result.logs["ball_state"][-1, BALL_POSITION][2] - result.scenario.plant.ball.radius
    assert bottom > result.scenario.plant.environment.height + 0.015
    free = judged["lift"]
    assert free["kind"] == "free"
    assert free["figures"]["contact_samples"] == 0
    assert free["figures"]["verdicts"]["contact_free"]
    assert "contact_force" not in free["figures"]["verdicts"]
    # the contact force is judged where it is commanded, and there the ball is in contact
    press = judged["press"]["figures"]
    assert press["contact_samples"] == press["samples"] > 0
    assert judged["press"]["figures"]["verdicts"]["contact_force"]
    assert "contact_force" not in judged["release"]["figures"]["verdicts"]
    assert result.status == "met", result.summary["missed"]


def test_missed_names_the_segment_and_the_command(slide_and_lift):
    summary = copy.deepcopy(slide_and_lift.summary)
    assert missed_commands(summary) == []
    slide = next(segment for segment in summary["segments"] if segment["name"] == "slide")
    slide["figures"]["tangential_position_error_m"] = 2 * ACCEPTANCE.position_m
    planned = next(segment for segment, _, _ in segment_windows(slide_and_lift.scenario)
                   if segment.name == "slide")
    slide["figures"]["verdicts"] = segment_verdicts(slide["figures"], planned)
    assert missed_commands(summary) == ["slide.tangential_position"]
    summary["segments"][-1]["figures"] = None
    assert missed_commands(summary)[-1] == "lift (not reached)"


def test_compare_tabulates_a_task_of_segments(slide_and_lift):
    from drake_coop.studies.compare import comparison_table

    table = comparison_table({"HeckCascade": slide_and_lift.summary})
    row = next(line for line in table.splitlines() if line.startswith("HeckCascade"))
    assert row.split()[1:3] == ["met", "yes"]
    assert "(5)" in row  # the contact force commanded in the segments that press


def test_a_slide_reports_the_friction_it_meets(slide_and_lift):
    """Frictionless (the paper's surface) the slide meets none; on the discrete cell with
    μ = 0.3 the friction force reaches μ f_n while the ball slides, and its mean ratio to the
    normal force stays below μ (the slide starts and ends at rest, where the ball sticks)."""
    frictionless = _segments(slide_and_lift)["slide"]["figures"]
    assert frictionless["friction_force_N"] < 1e-6 and frictionless["friction_to_normal"] < 1e-6
    scenario = load_scenario(SLIDE_AND_LIFT)
    scenario.plant.formulation = discrete_formulation()
    scenario.plant.environment.friction = 0.3
    result = run_scenario(scenario)
    slide = _segments(result)["slide"]["figures"]
    window = _window(result, "slide")
    normal = contact_normal_force(result.scenario, result.logs)[window]
    friction = np.linalg.norm(contact_friction_force(result.scenario, result.logs)[window], axis=1)
    assert slide["friction_force_N"] == pytest.approx(friction.max())
    assert np.all(friction <= 0.3 * normal * (1 + 1e-3) + 1e-9)  # inside Coulomb's cone
    assert np.any(friction >= 0.3 * normal * (1 - 1e-3))  # and on it: sliding
    assert 0.5 * 0.3 < slide["friction_to_normal"] < 0.3
    labels = [line.get_label() for line in figure_4(result).axes[1].lines]
    assert "friction |f_t|" in labels and "μ f_ext (μ = 0.3)" in labels
