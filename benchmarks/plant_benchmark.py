"""Benchmarks: real-time factors of the plant alone and of the paper's scenario, one run.

    .venv/bin/python benchmarks/plant_benchmark.py [--repeats 3]

First table: 1 s of the cell (paper defaults) held still, by drake_coop's Python
``GravityCompensation`` at 1 kHz or by Drake's C++ ``InverseDynamicsController``, integrated with
the default semi-explicit Euler (step from the plant's modes) or with implicit Euler (error
control, steps <= 1 ms); then the full paper scenario (``drake-coop run``'s simulation, without
writing files). Each figure is the best of ``--repeats`` runs of simulated time / wall time of the
simulation alone; ratios are relative to the first row of this same run.

Second table: the mean wall time per control tick of each stage's Python code in the paper
scenario (exclusive: time spent in a stage's own callbacks, not in the stages it evaluates).
"""

import argparse
import collections
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drake_coop.config import PlantConfig
from drake_coop.diagrams import build_hold_diagram
from drake_coop.integration import grasp_simulator_config
from drake_coop.run import run_scenario
from drake_coop.scenario import Scenario
from drake_coop.systems import (
    commanded_task,
    contact_force,
    external_impedance,
    internal_impedance,
    internal_wrench_estimator,
    motion_controller,
    object_kinematics,
    wrench_sensor,
)


def hold_real_time_factor(controller: str, scheme: str, duration: float) -> tuple[float, int]:
    hold = build_hold_diagram(PlantConfig(), controller)
    config = grasp_simulator_config(hold.diagram, 1e-3, scheme)
    simulator = Simulator(hold.diagram)
    ApplySimulatorConfig(config, simulator)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - start
    return duration / wall, simulator.get_integrator().get_num_steps_taken()


def scenario_real_time_factor() -> tuple[float, int]:
    result = run_scenario(Scenario())
    assert result.status == "ok", result.error
    step = result.summary["integrator"]["step_s"]
    return result.summary["real_time_factor"], round(result.simulated_time / step)


#: The Python callbacks of each stage, timed exclusively.
STAGES = {
    "CommandedTask": (commanded_task.CommandedTask,
                      ["_calc_motion", "_calc_internal", "_calc_contact"]),
    "ExternalImpedance": (external_impedance.ExternalImpedance,
                          ["_calc_desired", "_update", "commanded_leader"]),
    "ObjectToEndEffectors": (object_kinematics.ObjectToEndEffectors,
                             ["_calc_all", "_calc_compensated"]),
    "InternalWrenchEstimator": (internal_wrench_estimator.InternalWrenchEstimator,
                                ["_calc_split"]),
    "InternalImpedance (per arm)": (internal_impedance.InternalImpedance,
                                    ["_calc_reference", "_update"]),
    "MotionController (per arm)": (motion_controller.MotionController, ["_update"]),
    "ForceTorqueSensor (per arm)": (wrench_sensor.ForceTorqueSensor, ["_calc_wrench"]),
    "ContactForceSensor (logging)": (contact_force.ContactForceSensor, ["_calc"]),
}


def stage_tick_times() -> dict[str, float]:
    """Exclusive Python wall time per control tick of each stage, in µs (per arm where noted)."""
    totals = collections.Counter()
    stack = []
    originals = []

    def timed(stage, method):
        def wrapper(*args, **kwargs):
            stack.append(0.0)
            start = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                children = stack.pop()
                totals[stage] += elapsed - children
                if stack:
                    stack[-1] += elapsed
        return wrapper

    for stage, (cls, names) in STAGES.items():
        for name in names:
            method = getattr(cls, name)
            originals.append((cls, name, method))
            setattr(cls, name, timed(stage, method))
    try:
        scenario = Scenario()
        result = run_scenario(scenario)
    finally:
        for cls, name, method in originals:
            setattr(cls, name, method)
    ticks = result.simulated_time * scenario.controller.rate
    arms = len(scenario.plant.arms)
    return {stage: totals[stage] / ticks * 1e6 / (arms if "per arm" in stage else 1)
            for stage in STAGES}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    grasp = PlantConfig().grasp
    rows = [
        ("hold, GravityCompensation (Python, 1 kHz)", "semi_explicit_euler",
         lambda: hold_real_time_factor("gravity_compensation", "semi_explicit_euler", 1.0)),
        ("hold, InverseDynamicsController (C++)", "semi_explicit_euler",
         lambda: hold_real_time_factor("inverse_dynamics", "semi_explicit_euler", 1.0)),
        ("hold, GravityCompensation (Python, 1 kHz)", "implicit_euler",
         lambda: hold_real_time_factor("gravity_compensation", "implicit_euler", 1.0)),
        ("hold, InverseDynamicsController (C++)", "implicit_euler",
         lambda: hold_real_time_factor("inverse_dynamics", "implicit_euler", 1.0)),
        ("paper scenario, full cascade (1 kHz)", "semi_explicit_euler",
         scenario_real_time_factor),
    ]
    print(f"Real-time factors, 1 s simulated, grasp {grasp.translational_stiffness:g} N/m, "
          f"damping ratio {grasp.damping_ratio:g}; best of {args.repeats}")
    print(f"{'diagram':<44} {'integrator':<20} {'real-time factor':>16} {'ratio':>6} "
          f"{'steps':>7}")
    baseline = None
    for label, scheme, measure in rows:
        rtf, steps = max(measure() for _ in range(args.repeats))
        baseline = baseline or rtf
        print(f"{label:<44} {scheme:<20} {rtf:>15.2f}x {rtf / baseline:>6.2f} {steps:>7d}")
    print("\nPython wall time per control tick in the paper scenario (exclusive, mean):")
    times = stage_tick_times()
    for stage, microseconds in times.items():
        print(f"  {stage:<32} {microseconds:7.1f} us")
    total = sum(t * (2 if "per arm" in s else 1) for s, t in times.items())
    print(f"  {'all stages (2 arms)':<32} {total:7.1f} us")


if __name__ == "__main__":
    np.set_printoptions(precision=4)
    main()
