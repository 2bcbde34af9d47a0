"""The logged signals' names and layouts (drake_coop.diagrams.logs): every signal every
controller logs has a layout as wide as the signal, the names agree with the layout constants
of drake_coop.math, and docs/conventions.md lists what the code says."""

from pathlib import Path

import numpy as np
import pytest

from drake_coop.config.controllers import controller_names, default_config
from drake_coop.config.scenario import Scenario, three_arm_scenario
from drake_coop.diagrams import logs
from drake_coop.diagrams.scenario_diagram import DERIVED_SIGNALS, build_diagram
from drake_coop.math.signals import ANGULAR_VELOCITY, POSITION, ROTATION
from drake_coop.math.spatial import BALL_POSITION, BALL_QUATERNION, DRAKE_LINEAR, LINEAR

CONVENTIONS = Path(__file__).resolve().parents[2] / "docs" / "conventions.md"


def _variants():
    for name in controller_names():
        scenario = Scenario()
        scenario.controller = default_config(name)
        yield name, scenario
    adaptive = Scenario()
    adaptive.controller.contact_force_correction = "adaptive"
    yield "HeckCascade adaptive", adaptive
    faulty = three_arm_scenario()
    faulty.faults.sensors.bias_force_N = [0.1, 0.0, 0.0]
    yield "three arms, sensor faults", faulty


@pytest.mark.parametrize("label, scenario", list(_variants()), ids=lambda value: str(value)
                         if isinstance(value, str) else "")
def test_every_logged_signal_is_as_wide_as_its_columns(label, scenario):
    built = build_diagram(scenario, monitor=True)
    arms = [arm.name for arm in scenario.plant.arms]
    widths = {name: logger.rows.stop - logger.rows.start
              for name, logger in built.loggers.items()}
    widths["internal_wrenches"] = 6 * len(arms)
    assert set(DERIVED_SIGNALS) <= set(widths)
    for name, width in widths.items():
        assert logs.layout(name, arms) is not None, f"{label}: {name} has no layout"
        columns = logs.column_names(name, width, arms)
        assert len(columns) == width == len(set(columns)), (label, name)
    table = logs.log_table({"time": np.zeros(2)} | {name: np.zeros((2, width))
                                                    for name, width in widths.items()}, arms)
    assert table.shape == (2, 1 + sum(widths.values()))
    assert table.columns.is_unique


def test_a_width_that_does_not_fit_is_refused_and_an_unknown_signal_is_numbered():
    with pytest.raises(ValueError, match=r"'ball_state' has 12 components; its layout names 13"):
        logs.column_names("ball_state", 12, ["arm1"])
    with pytest.raises(ValueError, match=r"'internal_wrenches' has 6 components"):
        logs.column_names("internal_wrenches", 6, ["arm1", "arm2"])
    assert logs.column_names("arm1.joint_pd_torque", 2, ["arm1"]) == \
        ["arm1.joint_pd_torque[0]", "arm1.joint_pd_torque[1]"]
    assert logs.column_names("V3", 1, ["arm1"]) == ["V3"]
    assert logs.column_names("V1", 2, ["a", "b"]) == ["V1.a", "V1.b"]
    assert logs.column_names("arm2.state", 4, ["arm1", "arm2"]) == \
        ["arm2.state.q1", "arm2.state.q2", "arm2.state.v1", "arm2.state.v2"]


def test_the_names_agree_with_the_layout_constants():
    assert logs.MOTION[POSITION] == ("position.x", "position.y", "position.z")
    assert logs.MOTION[ROTATION][1] == "rotation.xy"  # R row-major: R_xy is the second entry
    assert logs.MOTION[ANGULAR_VELOCITY] == tuple(f"angular_velocity.{a}" for a in "xyz")
    assert logs.WRENCH[LINEAR] == ("fx", "fy", "fz")
    assert logs.DRAKE_WRENCH[DRAKE_LINEAR] == ("fx", "fy", "fz")
    assert logs.BALL_STATE[BALL_POSITION] == ("position.x", "position.y", "position.z")
    assert logs.BALL_STATE[BALL_QUATERNION][0] == "quaternion.w"
    for names in (logs.MOTION, logs.WRENCH, logs.DRAKE_WRENCH, logs.BALL_STATE):
        assert all(names) and len(set(names)) == len(names)


def test_the_conventions_list_the_codes_layouts():
    text = CONVENTIONS.read_text()
    for names in (logs.MOTION, logs.WRENCH, logs.DRAKE_WRENCH, logs.BALL_STATE):
        assert " ".join(names) in text
    for name in [*logs.LAYOUTS, *(f"<arm>.{name}" for name in logs.ARM_LAYOUTS)]:
        assert f"`{name}`" in text, name


def test_a_log_name_is_dotted():
    from drake_coop.diagrams.scenario_diagram import LOG_NAME

    assert LOG_NAME.fullmatch("arm1.reference_motion") and LOG_NAME.fullmatch("V3")
    assert not LOG_NAME.fullmatch("arm1/reference_motion")
    assert not LOG_NAME.fullmatch("a.b.c")
