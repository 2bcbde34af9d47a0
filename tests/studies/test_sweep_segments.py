"""A sweep over a task of segments: runs.csv has each segment's figures and verdict."""

from pathlib import Path

import pytest
from scenarios import as_segments, exact_quick

from drake_coop.config.scenario import scenario_yaml
from drake_coop.run import run_scenario
from drake_coop.studies import sweep as sweeps
from drake_coop.studies.sweep.table import SEGMENT_FIGURES, columns, summary_row

ROOT = Path(__file__).resolve().parents[2]


def test_a_sweep_over_a_shipped_task_has_its_segments_columns():
    sweep = sweeps.load_sweep(
        f"base: {ROOT / 'scenarios' / 'force_profile.yaml'}\n"
        "axes:\n- key: plant.environment.stiffness\n  values: [10000.0, 20000.0]\n")
    assert sweep.segments == ("approach", "press_2N", "press_8N", "press_4N")
    names = columns(sweep.axes, sweep.segments)
    assert names[-len(SEGMENT_FIGURES) - 1:] == [
        *(f"segment.press_4N.{figure}" for figure in SEGMENT_FIGURES), "segment.press_4N.met"]
    assert all(run.segments == sweep.segments for run in sweep.runs)


def test_a_task_of_one_motion_adds_no_segment_columns():
    sweep = sweeps.load_sweep("base: paper\naxes:\n- key: task.squeeze_force\n"
                              "  values: [8.0, 12.0]\n")
    assert sweep.segments == ()
    assert not any(name.startswith("segment.") for name in columns(sweep.axes, sweep.segments))


def test_a_segment_tasks_row_holds_each_segments_figures():
    scenario = as_segments(exact_quick())
    result = run_scenario(scenario)
    row = summary_row(result.summary)
    for segment in result.summary["segments"]:
        figures = segment["figures"]
        assert row[f"segment.{segment['name']}.object_position_error_m"] == \
            figures["object_position_error_m"]
        assert row[f"segment.{segment['name']}.internal_force_error_N"] == \
            max(figures["internal_force_error_N"])
        assert row[f"segment.{segment['name']}.met"] is figures["verdicts"]["met"]
    # and the sweep of that scenario names the same segments
    sweep = sweeps.load_sweep(_sweep_of(scenario))
    assert sweep.segments == tuple(segment["name"] for segment in result.summary["segments"])


def _sweep_of(scenario) -> str:
    """A sweep of one run: ``scenario`` inline as its base."""
    indented = "\n".join("  " + line for line in scenario_yaml(scenario).splitlines())
    return f"base:\n{indented}\naxes:\n- key: task.segments[1].contact.force\n  values: [5.0]\n"


@pytest.mark.parametrize("name", ["wipe", "carry_and_place"])
def test_every_shipped_task_names_its_segments(name):
    sweep = sweeps.load_sweep(f"base: {ROOT / 'scenarios' / (name + '.yaml')}\n"
                              "axes:\n- key: controller.rate\n  values: [1000]\n")
    assert len(sweep.segments) >= 4
