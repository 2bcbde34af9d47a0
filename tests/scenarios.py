"""Scenarios the tests run: the paper's task five times faster, 0.2 s long (about a fifth of the
paper run's cost), as an object or as ``--set`` options."""

from drake_coop.config.scenario import Scenario, TaskConfig

#: The task's times that :func:`quick` divides by five.
TIMES = ("motion_start", "motion_end", "squeeze_start", "squeeze_end", "contact_start",
         "contact_end")


def quick(scenario: Scenario | None = None, path_checks: int | None = None) -> Scenario:
    """``scenario`` (default: the paper's) with its task five times faster and 0.2 s long;
    ``path_checks``, if given, replaces ``simulation.path_checks``."""
    scenario = Scenario() if scenario is None else scenario
    for name in TIMES:
        setattr(scenario.task, name, getattr(scenario.task, name) / 5.0)
    scenario.simulation.duration = 0.2
    if path_checks is not None:
        scenario.simulation.path_checks = path_checks
    return scenario


def quick_options() -> list[str]:
    """:func:`quick` of the paper's scenario, without path checks, as ``--set`` options."""
    task = Scenario().task
    settings = [f"task.{name}={getattr(task, name) / 5.0}" for name in TIMES]
    settings += ["simulation.duration=0.2", "simulation.path_checks=0"]
    return [word for setting in settings for word in ("--set", setting)]


def exact_quick(path_checks: int = 0) -> Scenario:
    """The paper's task on times that are sums of powers of two (0.125 s of motion, the squeeze
    ramped over 0.0625 s, the contact force over 0.125–0.1875 s, 0.25 s long), so that its
    segment form (:func:`as_segments`) names the very same times."""
    scenario = Scenario()
    task = scenario.task
    task.motion_end, task.squeeze_end = 0.125, 0.0625
    task.contact_start, task.contact_end = 0.125, 0.1875
    scenario.simulation.duration = 0.25
    scenario.simulation.path_checks = path_checks
    return scenario


def as_segments(scenario: Scenario) -> Scenario:
    """``scenario``'s task of one motion written as two segments, ``approach`` (the motion, the
    squeeze's ramp) and ``press`` (the contact force's ramp, to the end of the run); for a task
    whose motion and squeeze start at 0 and whose contact force starts as the motion ends."""
    import copy

    from drake_coop.config.segments import ForceConfig, SegmentConfig, TurnConfig

    task = scenario.task
    assert task.motion_start == task.squeeze_start == 0.0
    assert task.contact_start == task.motion_end
    converted = copy.deepcopy(scenario)
    converted.task = TaskConfig()  # a task of segments leaves the flat keys at their defaults
    converted.task.segments = [
        SegmentConfig(name="approach", end_time=task.motion_end,
                      position=list(task.final_position),
                      turn=TurnConfig(axis=list(task.rotation_axis), deg=task.rotation_deg),
                      end_speed=task.touchdown_speed,
                      squeeze=ForceConfig(force=task.squeeze_force, ramp=task.squeeze_end)),
        SegmentConfig(name="press", end_time=scenario.simulation.duration,
                      contact=ForceConfig(force=task.contact_force,
                                          ramp=task.contact_end - task.contact_start))]
    return converted
