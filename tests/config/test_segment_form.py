"""Tasks of segments in the scenario file (drake_coop.config.segments): the form, its refusals,
the shipped task files, and the commanded motion joined across segments."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform

from drake_coop.cli import EXIT_MET, main
from drake_coop.config.keys import scenario_tree
from drake_coop.config.scenario import (
    Scenario,
    contact_hold_time,
    hold_task,
    load_scenario,
    motion_window,
    scenario_yaml,
    task_plan,
    validate_scenario,
)
from drake_coop.diagrams.cell import surface_normal
from drake_coop.diagrams.scenario_diagram import make_segmented_task
from drake_coop.errors import ConfigError
from drake_coop.math.signals import ACCELERATION, ANGULAR_VELOCITY, POSITION, TWIST, VELOCITY
from drake_coop.math.spatial import LINEAR

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted((ROOT / "scenarios").glob("*.yaml"))
TASKS = ("wipe", "carry_and_place", "press_and_turn", "force_profile", "turn_then_touch")

#: A partial file: down onto the surface, press, slide, let go, lift off.
SLIDE = """\
base: paper
task:
  segments:
  - name: approach
    duration: 0.5
    position: [0.35, 0.0, 0.5]
    squeeze: {force: 10.0, ramp: 0.2}
  - name: press
    duration: 0.3
    contact: {force: 5.0, ramp: 0.2}
  - name: slide
    duration: 1.0
    position: [0.40, 0.0, 0.5]
  - name: release
    duration: 0.3
    contact: {force: 0.0}
  - name: lift
    end_time: 2.5
    position: [0.40, 0.0, 0.55]
simulation:
  duration: 2.5
"""


def _with(old: str, new: str) -> str:
    assert SLIDE.count(old) == 1, old
    return SLIDE.replace(old, new)


def test_a_task_of_segments_is_planned_as_written():
    scenario = load_scenario(SLIDE)
    plan = task_plan(scenario)
    names = ["approach", "press", "slide", "release", "lift"]
    assert [segment.name for segment in plan] == names
    assert [value for segment in plan for value in (segment.start, segment.end)] == \
        pytest.approx([0.0, 0.5, 0.5, 0.8, 0.8, 1.8, 1.8, 2.1, 2.1, 2.5])
    assert [segment.kind for segment in plan] == ["touch", "contact", "contact", "touch", "free"]
    assert [segment.slides for segment in plan] == [False, False, True, False, False]
    assert plan[2].dp == pytest.approx([0.05, 0.0, 0.0])
    assert (plan[3].contact_from, plan[3].contact_to, plan[3].contact_ramp_end) == (5.0, 0.0,
                                                                                    2.1)
    assert plan[4].squeeze_from == plan[4].squeeze_to == 10.0
    # the flat task keys are not used: a task of one motion has no plan
    assert task_plan(Scenario()) is None


def test_a_task_of_one_motion_still_loads_as_before():
    text = scenario_yaml(Scenario())
    assert "segments: []" in text
    flat = text.replace("  segments: []\n", "")
    assert scenario_tree(load_scenario(flat)) == scenario_tree(Scenario())


def test_segments_round_trip_through_drake_coop_config(capsys):
    assert main(["config", str(ROOT / "scenarios" / "wipe.yaml")]) == EXIT_MET
    printed = capsys.readouterr().out
    assert scenario_tree(load_scenario(printed)) == scenario_tree(
        load_scenario(ROOT / "scenarios" / "wipe.yaml"))


def test_set_reaches_a_segments_key(capsys):
    assert main(["config", str(ROOT / "scenarios" / "force_profile.yaml"),
                 "--set", "task.segments[2].contact.force=6"]) == EXIT_MET
    scenario = load_scenario(capsys.readouterr().out)
    assert [segment.contact_to for segment in task_plan(scenario)] == [0.0, 2.0, 6.0, 4.0]


def test_an_orientation_is_the_turn_to_it():
    turned = "    orientation: !AngleAxis {angle_deg: 30, axis: [0, 0, 1]}\n"
    scenario = load_scenario(_with("    position: [0.40, 0.0, 0.5]\n",
                                   "    position: [0.40, 0.0, 0.5]\n" + turned))
    turn = task_plan(scenario)[2].rotation
    assert turn == pytest.approx([0.0, 0.0, np.radians(30.0)])


@pytest.mark.parametrize("old, new, message", [
    ("    duration: 0.3\n    contact: {force: 5.0, ramp: 0.2}",
     "    duration: 0.3\n    contact: {force: 5.0, ramp: 0.4}",
     "task.segments[1].contact.ramp = 0.4: must be within [1e-06, 0.3] s"),
    ("    duration: 0.3\n    contact: {force: 5.0, ramp: 0.2}",
     "    duration: 0.3\n    end_time: 0.8\n    contact: {force: 5.0, ramp: 0.2}",
     "task.segments[1]: give exactly one of duration and end_time"),
    ("  - name: release", "  - name: slide", "task.segments[3].name = 'slide': must be unique"),
    ("    duration: 0.3\n    contact: {force: 0.0}", "    duration: 0.3",
     "task.segments[4].contact: a contact force is commanded only on the surface, and this "
     "segment ends off it"),
    ("    duration: 0.5\n    position: [0.35, 0.0, 0.5]",
     "    duration: 0.5\n    position: [0.35, 0.0, 0.49]",
     "task.segments[0].position = [0.35, 0.0, 0.49]: the ball's lowest point would be at "
     "z = 0.39 m, below the surface"),
    ("    duration: 1.0\n", "    duration: 1.0\n    start_speed: 0.05\n",
     "task.segments[2].start_speed = 0.05: must continue the previous segment's motion"),
    ("    duration: 1.0\n", "    duration: 1.0\n    end_speed: 0.2\n",
     "task.segments[2].end_speed = 0.2: must be within [0, 0.125] m/s"),
    ("    duration: 1.0\n", "    duration: 1.0\n    contact: {force: 4.0}\n",
     "task.segments[2].contact: a segment that moves on the surface under a contact force keeps "
     "its forces"),
    ("    duration: 1.0\n", "    duration: 0.01\n",
     "task.segments[2].duration = 0.01: must be at least 0.05 s"),
    ("    duration: 1.0\n", "    duration: 1.0\n    turn: {axis: [0, 0, 1], deg: 95}\n",
     "task.segments[2].turn.deg = 95.0: must be within (-90, 90) deg"),
    ("    duration: 1.0\n", "    duration: 1.0\n    turn: {axis: [0, 0, 0], deg: 5}\n",
     "task.segments[2].turn.axis: must not be zero"),
    ("  duration: 2.5\n", "  duration: 2.0\n",
     "simulation.duration = 2.0: must be at least the end of the last segment, 2.5 s"),
    ("    squeeze: {force: 10.0, ramp: 0.2}", "    squeeze: {force: -1.0, ramp: 0.2}",
     "task.segments[0].squeeze.force = -1.0: must be a force >= 0 N"),
    ("  - name: lift\n", "  - name: 2lift\n",
     "task.segments[4].name = '2lift': must be an identifier"),
])
def test_a_bad_segment_is_refused_naming_its_field(old, new, message):
    with pytest.raises(ConfigError) as refused:
        load_scenario(_with(old, new))
    assert message in str(refused.value)
    assert "\n" not in str(refused.value)


def test_an_unknown_segment_key_lists_the_keys():
    with pytest.raises(ConfigError, match=r"task.segments\[1\].force: unknown key; allowed keys: "
                                          r"name, duration, end_time, position, turn"):
        load_scenario(_with("    contact: {force: 5.0, ramp: 0.2}", "    force: 5.0"))


def test_the_shipped_tasks_load():
    assert {path.stem for path in SHIPPED} >= set(TASKS)
    for name in TASKS:
        scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
        assert task_plan(scenario)


def _task(scenario: Scenario):
    grasps = {arm.name: RigidTransform(np.asarray(arm.grasp_point, dtype=float))
              for arm in scenario.plant.arms}
    task = make_segmented_task(scenario, grasps, surface_normal(scenario.plant))
    return task, task.CreateDefaultContext()


def _motion(task, context, t: float) -> np.ndarray:
    context.SetTime(t)
    return task.GetOutputPort("commanded_motion").Eval(context).copy()


def test_segments_at_matching_speeds_join_with_continuous_velocity():
    scenario = load_scenario(ROOT / "scenarios" / "wipe.yaml")
    task, context = _task(scenario)
    plan = {segment.name: segment for segment in task_plan(scenario)}
    for name in ("slide", "slow_down"):  # 5 cm/s across both ends of the slide
        t = plan[name].start
        before, after = _motion(task, context, t - 1e-9), _motion(task, context, t)
        speed = np.linalg.norm(after[VELOCITY])
        assert speed == pytest.approx(0.05, rel=1e-9)
        assert np.linalg.norm(after[TWIST] - before[TWIST]) < 1e-7
        assert np.linalg.norm(after[ACCELERATION] - before[ACCELERATION]) < 1e-5
        assert np.linalg.norm(after[POSITION] - before[POSITION]) < 1e-9
    # in the slide the speed is constant: s = τ
    middle = 0.5 * (plan["slide"].start + plan["slide"].end)
    assert np.linalg.norm(_motion(task, context, middle)[VELOCITY]) == pytest.approx(0.05,
                                                                                    rel=1e-9)
    # the lift leaves the surface at rest
    assert np.linalg.norm(_motion(task, context, plan["lift"].start)[VELOCITY]) < 1e-12


def test_a_touchdown_stops_the_command_at_the_surface():
    scenario = load_scenario(_with("    squeeze: {force: 10.0, ramp: 0.2}",
                                   "    squeeze: {force: 10.0, ramp: 0.2}\n"
                                   "    end_speed: 0.1"))
    task, context = _task(scenario)
    landing = _motion(task, context, 0.5 - 1e-9)
    assert np.linalg.norm(landing[VELOCITY]) == pytest.approx(0.1, rel=1e-6)
    held = _motion(task, context, 0.5)
    assert np.linalg.norm(held[VELOCITY]) == 0.0 and np.linalg.norm(held[ANGULAR_VELOCITY]) == 0.0
    assert held[POSITION] == pytest.approx([0.35, 0.0, 0.5], abs=1e-12)


def test_the_contact_force_is_zero_before_the_lift():
    scenario = load_scenario(SLIDE)
    task, context = _task(scenario)
    port = task.GetOutputPort("commanded_contact_wrench")
    for t in np.linspace(2.1, 2.5, 9):  # the lift
        context.SetTime(t)
        assert np.all(port.Eval(context) == 0.0)
    context.SetTime(1.0)  # the slide presses 5 N into the surface
    assert port.Eval(context)[LINEAR] == pytest.approx([0.0, 0.0, -5.0])


def test_set_refuses_a_task_key_a_task_of_segments_does_not_use(capsys):
    assert main(["config", str(ROOT / "scenarios" / "wipe.yaml"),
                 "--set", "task.contact_force=3"]) == 2
    assert ("--set task.contact_force: not used by a task of segments"
            in capsys.readouterr().err)


def test_a_file_refuses_a_task_key_a_task_of_segments_does_not_use(tmp_path):
    """A flat task key beside ``segments`` would be ignored: it is refused, in a file as in a
    scenario built in Python; left at its default (as ``drake-coop config`` prints it) it is not."""
    partial = tmp_path / "press_harder.yaml"
    partial.write_text(f"base: {ROOT / 'scenarios' / 'wipe.yaml'}\ntask:\n  contact_force: 3\n")
    with pytest.raises(ConfigError, match=r"^task\.contact_force = 3\.0: a task of segments does "
                                          r"not use it"):
        load_scenario(partial)
    scenario = load_scenario(ROOT / "scenarios" / "wipe.yaml")
    assert scenario_yaml(load_scenario(scenario_yaml(scenario))) == scenario_yaml(scenario)
    scenario.task.squeeze_force = 4.0
    with pytest.raises(ConfigError, match=r"^task\.squeeze_force = 4\.0: a task of segments"):
        validate_scenario(scenario)


@pytest.mark.parametrize("name, end, pressed_at, squeeze, contact", [
    ("wipe", 4.1, None, 10.0, 0.0),                 # ends lifted off
    ("press_and_turn", 1.9, 1.9, 10.0, 5.0),        # ends turned, pressing
    ("force_profile", 0.5, 1.5, 10.0, 8.0),         # held at its strongest press
])
def test_the_stability_checks_hold_the_end_of_the_motion(name, end, pressed_at, squeeze,
                                                         contact):
    scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
    assert motion_window(scenario) == pytest.approx((0.0, end))
    time = contact_hold_time(scenario)
    assert time == (None if pressed_at is None else pytest.approx(pressed_at))
    held = hold_task(scenario, [0.4, 0.0, 0.5])
    assert not held.segments and held.final_position == [0.4, 0.0, 0.5]
    assert (held.squeeze_force, held.contact_force, held.rotation_deg) == (squeeze, contact, 0.0)


def test_a_segment_force_beyond_the_cells_model_is_refused():
    """A squeeze or contact force whose deflection of the sensors or the surface exceeds a tenth
    of the ball's radius is refused naming the segment's field and the largest force allowed."""
    text = (ROOT / "scenarios" / "force_profile.yaml").read_text()
    with pytest.raises(ConfigError, match=r"^task\.segments\[2\]\.contact\.force = 500(\.0)?: "
                                          r"must be at most 100 N"):
        load_scenario(text.replace("force: 8.0", "force: 500.0"))
