"""Scenarios the tests run: the paper's task five times faster, 0.2 s long (about a fifth of the
paper run's cost), as an object or as ``--set`` options."""

from drake_coop.config.scenario import Scenario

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
