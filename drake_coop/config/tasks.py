"""Tasks by name or by file: ``--task NAME|FILE`` and a sweep's ``task`` key.

A task named is the ``task`` section of a scenario and the ``simulation.duration`` it runs for:
``paper`` (the paper's), a shipped scenario whose task is a sequence of segments (``wipe``,
``carry_and_place``, ...: the source tree's ``scenarios/`` folder), or any scenario file.
"""

import copy
import re
from pathlib import Path

from drake_coop.config.messages import show
from drake_coop.config.scenario import Scenario, TaskConfig, load_scenario
from drake_coop.errors import ConfigError

#: The shipped scenarios (the source tree's ``scenarios/`` folder): their tasks can be named.
SHIPPED_SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def task_names() -> list[str]:
    """The tasks :func:`named_task` knows by name: ``paper`` and each shipped scenario whose
    task is a sequence of segments (``wipe``, ``carry_and_place``, ...)."""
    names = ["paper"]
    if SHIPPED_SCENARIOS.is_dir():
        for path in sorted(SHIPPED_SCENARIOS.glob("*.yaml")):
            if re.search(r"^\s+segments:", path.read_text(encoding="utf-8"), re.MULTILINE):
                names.append(path.stem)
    return names


def named_task(value: str, field: str = "task", base_dir: Path | None = None
               ) -> tuple[TaskConfig, float]:
    """The task ``value`` names and the ``simulation.duration`` it runs for: ``paper`` (the
    paper's), a name of :func:`task_names` (its shipped scenario's), or a scenario file (a path
    ending in ``.yaml``, relative to ``base_dir`` or the working directory), whose task and
    duration it takes. ConfigError naming ``field`` otherwise."""
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{field} = {show(value)}: must name a task ({', '.join(task_names())}) "
                          f"or a scenario file")
    if value == "paper":
        scenario = Scenario()
    elif value.endswith((".yaml", ".yml")):
        path = Path(value) if Path(value).is_absolute() or base_dir is None else base_dir / value
        if not path.is_file():
            raise ConfigError(f"{field} = {value!r}: no such scenario file")
        scenario = load_scenario(path)
    elif value in task_names():
        scenario = load_scenario(SHIPPED_SCENARIOS / f"{value}.yaml")
    else:
        raise ConfigError(f"{field} = {value!r}: not a task; the tasks: "
                          f"{', '.join(task_names())} (or a scenario file, FILE.yaml)")
    return scenario.task, scenario.simulation.duration


def with_task(scenario: Scenario, value: str, field: str = "--task") -> Scenario:
    """``scenario`` with the task ``value`` names (:func:`named_task`): its task and its
    ``simulation.duration`` replaced, everything else as it was (not yet validated)."""
    task, duration = named_task(value, field)
    changed = copy.deepcopy(scenario)
    changed.task = copy.deepcopy(task)
    changed.simulation.duration = duration
    return changed
