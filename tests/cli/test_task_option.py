"""A task by name or by file: ``--task`` on the command line, ``task`` in a sweep file."""

from pathlib import Path

import pytest

from drake_coop.cli import main
from drake_coop.config.scenario import load_scenario
from drake_coop.config.tasks import named_task, task_names
from drake_coop.errors import ConfigError
from drake_coop.studies import sweep as sweeps

ROOT = Path(__file__).resolve().parents[2]


def test_the_shipped_tasks_have_names():
    assert task_names() == ["paper", "carry_and_place", "force_profile", "press_and_turn",
                            "turn_then_touch", "wipe"]
    task, duration = named_task("wipe")
    assert task.segments and duration == load_scenario(ROOT / "scenarios" / "wipe.yaml") \
        .simulation.duration


def test_config_takes_a_task_by_name_into_another_cell(capsys):
    assert main(["config", str(ROOT / "scenarios" / "two_pandas.yaml"),
                 "--task", "force_profile"]) == 0
    text = capsys.readouterr().out
    assert "model: panda" in text and "name: press_8N" in text


def test_a_task_by_file_and_an_unknown_task(tmp_path, capsys):
    assert main(["config", "--task", str(ROOT / "scenarios" / "press_and_turn.yaml")]) == 0
    assert "segments:" in capsys.readouterr().out
    assert main(["config", "--task", "polish"]) == 2
    assert ("--task = 'polish': not a task; the tasks: paper, carry_and_place"
            in capsys.readouterr().err)
    with pytest.raises(ConfigError, match=r"task = 'none\.yaml': no such scenario file"):
        named_task("none.yaml", base_dir=tmp_path)


def test_a_sweep_runs_its_runs_over_tasks():
    sweep = sweeps.load_sweep("base: paper\naxes:\n- key: task\n"
                              "  values: [paper, force_profile]\n"
                              "- key: controller\n  values: [HeckCascade, HybridForcePosition]\n")
    durations = [load_scenario(run.scenario_text).simulation.duration for run in sweep.runs]
    assert durations == [1.0, 1.0, 2.0, 2.0]
    assert sweep.segments == ("approach", "press_2N", "press_8N", "press_4N")
    fixed = sweeps.load_sweep("base: paper\nset:\n  task: force_profile\naxes:\n"
                              "- key: task.segments[2].contact.force\n  values: [7.0, 9.0]\n")
    forces = [load_scenario(run.scenario_text).task.segments[2].contact.force
              for run in fixed.runs]
    assert forces == [7.0, 9.0]
    with pytest.raises(ConfigError, match=r"axes\[0\]\.values\[0\] = polish: not a task"):
        sweeps.load_sweep("base: paper\naxes:\n- key: task\n  values: [polish]\n")
