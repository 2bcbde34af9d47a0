"""The logged signals' names and layouts, and the logs as one labelled table.

A run logs every signal as an (N, size) array under its log name
(:func:`~drake_coop.diagrams.scenario_diagram.build_diagram`), the same name in
:attr:`~drake_coop.results.RunResult.logs` and in a run folder's ``log.npz``: ``ball_state``,
``commanded_motion``..., and per arm ``<arm>.<signal>`` (``arm1.state``). This module is where the
components of each signal are named (:data:`LAYOUTS`, :data:`ARM_LAYOUTS`), and
:func:`log_table` lays the logs out as a ``pandas.DataFrame`` with a ``time`` column and one
column per component, named ``<signal>.<component>`` (``arm1.measured_wrench.fx``,
``ball_state.position.z``, ``arm1.state.q3``); a signal of one component is a column of its own
name (``V3``).

:func:`log_at_ticks` adds the loggers, sampling at the log period only.

The layouts (world frame everywhere; the paper's order, translational part first, but for the
ball's state and contact wrench, which are Drake's):

* a motion (24, :mod:`drake_coop.math.signals`): ``position.x|y|z``, ``rotation.xx, .xy, .xz,
  .yx, ..., .zz`` (R row-major), ``velocity.x|y|z``, ``angular_velocity.x|y|z``,
  ``acceleration.x|y|z``, ``angular_acceleration.x|y|z``: ``commanded_motion`` x_oc,
  ``desired_object_motion`` x_od, ``force_commanded_motion``, ``object_motion`` (the object
  impedance's), ``<arm>.desired_motion`` x_id, ``<arm>.reference_motion`` x_ir;
* a wrench [f; μ] (6): ``fx, fy, fz, mx, my, mz``: ``<arm>.measured_wrench`` h_i (what the
  sensor reports; the wrench the hand exerts on the ball), ``<arm>.true_wrench`` (with sensor
  faults, the wrench itself), ``commanded_contact_wrench`` h_ext,c;
* stacked wrenches of every arm (6n): ``<arm>.fx, ..., <arm>.mz`` arm by arm:
  ``desired_internal_wrenches`` h_Iid, ``internal_wrenches`` h_I, ``desired_wrenches`` (the
  object impedance's);
* the ball's contact wrench, Drake's [τ; f] (6): ``mx, my, mz, fx, fy, fz``
  (``ball_contact_wrench``, the plant's contact wrench on the ball);
* the ball's state, Drake's (13, :mod:`drake_coop.math.spatial`): ``quaternion.w|x|y|z``,
  ``position.x|y|z``, ``angular_velocity.x|y|z``, ``velocity.x|y|z`` (``ball_state``);
* an arm's state (2 n_q): ``q1 ... qn`` (rad) then ``v1 ... vn`` (rad/s), joints from the base
  (``<arm>.state``); its joint torques (n_q): ``tau1 ... taun`` (N m, ``<arm>.joint_torque``);
* one value per arm: ``<arm>`` (the Lyapunov monitor's ``V1``, ``V1_dot``, ``V2``, ``V2_dot``,
  ``V2_dot_26``); one value: the signal's own name (``V3``, ``V3_dot``,
  ``environment_stiffness_estimate``, N/m).

A signal this module does not know (a controller's own, registered from outside) is numbered:
``<signal>[0]``, ``<signal>[1]``...
"""

import numpy as np
from pydrake.systems.framework import DiagramBuilder, OutputPort, TriggerType
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from drake_coop.math.signals import (
    ANGULAR_ACCELERATION,
    ANGULAR_VELOCITY,
    LINEAR_ACCELERATION,
    MOTION_SIZE,
    POSITION,
    ROTATION,
    VELOCITY,
)
from drake_coop.math.spatial import (
    ANGULAR,
    BALL_ANGULAR_VELOCITY,
    BALL_POSITION,
    BALL_QUATERNION,
    BALL_STATE_SIZE,
    BALL_VELOCITY,
    DRAKE_ANGULAR,
    DRAKE_LINEAR,
    LINEAR,
    SPATIAL_SIZE,
)
from drake_coop.systems.lyapunov_monitor import PER_ARM_OUTPUTS, SCALAR_OUTPUTS

_XYZ = ("x", "y", "z")


def log_at_ticks(port: OutputPort, builder: DiagramBuilder, period: float) -> VectorLogSink:
    """A ``VectorLogSink`` of ``port`` that samples every ``period`` and on nothing else: a
    forced publish (``publish_every_time_step``, a Meshcat recording's per-step publish) adds
    no samples between the ticks."""
    return LogVectorOutput(port, builder, {TriggerType.kPeriodic}, period)


def _laid_out(size: int, *parts: tuple[slice, list[str]]) -> tuple[str, ...]:
    """The component names of a vector of ``size``, each part's names at its slice."""
    names = [""] * size
    for part, part_names in parts:
        names[part] = part_names
    return tuple(names)


def _axes(prefix: str) -> list[str]:
    return [f"{prefix}.{axis}" for axis in _XYZ]


#: The component names of a motion, a wrench [f; μ], Drake's [τ; f] and the ball's state.
MOTION = _laid_out(
    MOTION_SIZE, (POSITION, _axes("position")),
    (ROTATION, [f"rotation.{row}{column}" for row in _XYZ for column in _XYZ]),
    (VELOCITY, _axes("velocity")), (ANGULAR_VELOCITY, _axes("angular_velocity")),
    (LINEAR_ACCELERATION, _axes("acceleration")),
    (ANGULAR_ACCELERATION, _axes("angular_acceleration")))
WRENCH = _laid_out(SPATIAL_SIZE, (LINEAR, ["fx", "fy", "fz"]), (ANGULAR, ["mx", "my", "mz"]))
DRAKE_WRENCH = _laid_out(SPATIAL_SIZE, (DRAKE_LINEAR, ["fx", "fy", "fz"]),
                         (DRAKE_ANGULAR, ["mx", "my", "mz"]))
BALL_STATE = _laid_out(
    BALL_STATE_SIZE, (BALL_QUATERNION, [f"quaternion.{part}" for part in "wxyz"]),
    (BALL_POSITION, _axes("position")), (BALL_ANGULAR_VELOCITY, _axes("angular_velocity")),
    (BALL_VELOCITY, _axes("velocity")))

#: Layouts that depend on the cell: of an arm's joints (their number from the width), of one
#: value per arm or of one value.
JOINT_STATE, JOINT_TORQUE, PER_ARM_WRENCH, PER_ARM_VALUE, SCALAR = (
    "joint state", "joint torque", "per-arm wrench", "per-arm value", "scalar")

#: The layout of each signal logged once per run, by its log name.
LAYOUTS: dict[str, tuple[str, ...] | str] = {
    "ball_state": BALL_STATE,
    "ball_contact_wrench": DRAKE_WRENCH,
    "commanded_motion": MOTION,
    "commanded_contact_wrench": WRENCH,
    "desired_internal_wrenches": PER_ARM_WRENCH,
    "internal_wrenches": PER_ARM_WRENCH,
    "force_commanded_motion": MOTION,
    "desired_object_motion": MOTION,
    "object_motion": MOTION,
    "desired_wrenches": PER_ARM_WRENCH,
    "environment_stiffness_estimate": SCALAR,
    **{name: PER_ARM_VALUE for name in PER_ARM_OUTPUTS},
    **{name: SCALAR for name in SCALAR_OUTPUTS},
}
#: The layout of each signal logged per arm, by the part of its log name after ``<arm>.``.
ARM_LAYOUTS: dict[str, tuple[str, ...] | str] = {
    "state": JOINT_STATE,
    "joint_torque": JOINT_TORQUE,
    "measured_wrench": WRENCH,
    "true_wrench": WRENCH,
    "desired_motion": MOTION,
    "reference_motion": MOTION,
}


def layout(name: str, arms: list[str]) -> tuple[str, ...] | str | None:
    """The layout of the signal logged as ``name`` in a cell of ``arms`` (names), or None if
    this module does not know it."""
    arm, dot, signal = name.partition(".")
    if dot:
        return ARM_LAYOUTS.get(signal) if arm in arms else None
    return LAYOUTS.get(name)


def component_names(name: str, width: int, arms: list[str]) -> tuple[str, ...]:
    """The names of the ``width`` components of the signal ``name`` (the module docstring);
    ValueError if ``width`` does not fit its layout."""
    found = layout(name, arms)
    if found is None:
        return tuple(f"[{i}]" for i in range(width))
    if found == JOINT_STATE and width % 2 == 0:
        joints = range(1, width // 2 + 1)
        names = tuple(f"q{i}" for i in joints) + tuple(f"v{i}" for i in joints)
    elif found == JOINT_TORQUE:
        names = tuple(f"tau{i}" for i in range(1, width + 1))
    elif found == PER_ARM_WRENCH:
        names = tuple(f"{arm}.{part}" for arm in arms for part in WRENCH)
    elif found == PER_ARM_VALUE:
        names = tuple(arms)
    elif found == SCALAR:
        names = ("",)
    elif isinstance(found, tuple):
        names = found
    else:
        names = ()
    if len(names) != width:
        raise ValueError(f"log {name!r} has {width} components; its layout names "
                         f"{len(names)} (arms: {', '.join(arms)})")
    return names


def column_names(name: str, width: int, arms: list[str]) -> list[str]:
    """The table's columns of the signal ``name``: ``<name>.<component>``, or ``<name>`` alone
    for a signal of one value (:func:`component_names`)."""
    return [f"{name}.{part}" if part and not part.startswith("[") else name + part
            for part in component_names(name, width, arms)]


def log_columns(logs: dict[str, np.ndarray], arms: list[str]) -> tuple[list[str], np.ndarray]:
    """(names, values) of the logs of a run of a cell of ``arms`` (names) as one table:
    ``time``, then every signal's components in the logs' order, named by
    :func:`column_names`; the values are the logged float64 numbers, one row a sample."""
    columns, blocks = ["time"], [np.asarray(logs["time"], dtype=float).reshape(-1, 1)]
    for name, data in logs.items():
        if name == "time":
            continue
        data = np.asarray(data, dtype=float)
        data = data.reshape(len(data), -1)
        columns += column_names(name, data.shape[1], arms)
        blocks.append(data)
    return columns, np.hstack(blocks)


def log_table(logs: dict[str, np.ndarray], arms: list[str]):
    """:func:`log_columns` as a ``pandas.DataFrame``, the values unchanged."""
    import pandas as pd

    columns, values = log_columns(logs, arms)
    return pd.DataFrame(values, columns=columns)


def log_csv(logs: dict[str, np.ndarray], arms: list[str]) -> str:
    """:func:`log_columns` as CSV text: a header row, then each number as Python's shortest
    repr that reads back to the same float64 (``pandas.read_csv`` gives the logged values bit
    for bit; about 0.2 s for a 1-s run, a third of ``DataFrame.to_csv``)."""
    columns, values = log_columns(logs, arms)
    rows = (",".join(map(repr, row)) for row in values.tolist())
    return ",".join(columns) + "\n" + "\n".join(rows) + "\n"
