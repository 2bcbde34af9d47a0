"""Benchmarks: real-time factors of the plant alone and of the paper's scenario, one run.

    .venv/bin/python benchmarks/plant_benchmark.py [--repeats 3]

First table: 1 s of the cell (paper defaults) held still, by drake_coop's Python
``GravityCompensation`` at 1 kHz or by Drake's C++ ``InverseDynamicsController``, integrated with
the default semi-explicit Euler (step from the plant's modes) or with implicit Euler (error
control, steps <= 1 ms); then the full paper scenario (``drake-coop run``'s simulation, without
writing files). Each figure is the best of ``--repeats`` runs of simulated time / wall time of the
simulation alone; ratios are relative to the first row of this same run.

Second table: the wall time of each stage's work in one control tick, measured on the stage alone
with its inputs fixed to their values in the paper scenario at t = 0.6 s.
"""

import argparse
import itertools
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drake_coop.config.controllers import GravityCompensationHold, JointInverseDynamicsHold
from drake_coop.config.plant import PlantConfig
from drake_coop.config.scenario import Scenario
from drake_coop.diagrams.hold import build_hold_diagram
from drake_coop.diagrams.integration import grasp_simulator_config
from drake_coop.diagrams.scenario_diagram import build_diagram
from drake_coop.run import run_scenario


def hold_real_time_factor(controller, scheme: str, duration: float) -> tuple[float, int]:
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
    assert result.status == "met", result.error
    step = result.summary["integrator"]["step_s"]
    return result.summary["real_time_factor"], round(result.simulated_time / step)


def _standalone_context(system, root_context):
    """A context of ``system`` alone, its inputs fixed to their values in ``root_context``."""
    context = system.CreateDefaultContext()
    inside = system.GetMyContextFromRoot(root_context)
    context.SetTimeStateAndParametersFrom(inside)
    for i in range(system.num_input_ports()):
        port = system.get_input_port(i)
        port.FixValue(context, port.Eval(inside))
    return context


def stage_tick_times(repeats: int = 2000) -> dict[str, float]:
    """Wall time (µs) of each stage's work in one control tick, the stage alone.

    The paper scenario runs to t = 0.6 s (in contact, squeezing); each stage then gets a context
    of its own with its inputs fixed to their values there, and does what it does once per tick
    (its outputs, its discrete update) ``repeats`` times. Before each repetition an input is
    re-fixed (or the time advanced) so that nothing is served from Drake's caches; that cost is
    measured alone and subtracted.
    """
    built = build_diagram(Scenario())
    stages_of = built.controller.stages
    simulator = Simulator(built.diagram)
    ApplySimulatorConfig(grasp_simulator_config(built.diagram), simulator)
    simulator.AdvanceTo(0.6)
    root = simulator.get_context()

    def outputs(*names):
        return lambda system, context: [system.GetOutputPort(n).Eval(context) for n in names]

    def with_update(*names):
        def work(system, context):
            outputs(*names)(system, context)
            system.EvalUniquePeriodicDiscreteUpdate(context)
        return work

    kinematics = stages_of["object_to_end_effectors"]
    stages = {
        "CommandedTask": (built.task, outputs("commanded_motion", "desired_internal_wrenches",
                                              "commanded_contact_wrench"), True),
        "ExternalImpedance": (stages_of["external_impedance"],
                              with_update("desired_motion", "force_commanded_motion",
                                          *(("object_wrench_rate",)
                                            if "wrench_rate_shares" in stages_of else ())),
                              False),
        "ObjectToEndEffectors": (kinematics, outputs("desired_motions"), False),
        "SqueezeDeflection": (stages_of["squeeze_deflection"], outputs("deflected_motions"),
                              False),
        "GraspComplianceCompensation (x_ir; x_id for the logs)": (
            stages_of["grasp_compliance_compensation"],
            outputs("compensated_reference_motions", "compensated_desired_motions"), False),
        "InternalWrenchEstimator": (stages_of["estimator"], outputs("wrench_split"), False),
        "InternalImpedance (per arm)": (stages_of["arm1/internal_impedance"],
                                        with_update("reference_motion"), False),
        "MotionController (per arm)": (stages_of["arm1/motion_controller"],
                                       lambda system, context:
                                       system.EvalUniquePeriodicDiscreteUpdate(context), False),
        "ForceTorqueSensors (all arms)": (built.cell.sensors,
                                          outputs(*(f"{arm.name}_measured_wrench"
                                                    for arm in built.cell.arms)), False),
    }
    if "wrench_rate_shares" in stages_of:  # the half-tick feed-forward (wrench_rate_feedforward)
        stages["WrenchRateShares"] = (stages_of["wrench_rate_shares"],
                                      outputs("arm_wrench_rates"), False)
    times = {}
    for stage, (system, work, time_driven) in stages.items():
        context = _standalone_context(system, root)
        if time_driven:
            def refresh(context=context):
                context.SetTime(context.get_time() + 1e-9)
        else:
            port = system.get_input_port(0)
            value = port.Eval(context).copy()
            if stage.startswith("ForceTorqueSensors"):
                # the scratch context skips unchanged states: alternate two
                values = itertools.cycle([value, value + 1e-12])

                def refresh(port=port, context=context, values=values):
                    port.FixValue(context, next(values))
            else:
                def refresh(port=port, context=context, value=value):
                    port.FixValue(context, value)
        start = time.perf_counter()
        for _ in range(repeats):
            refresh()
        baseline = time.perf_counter() - start
        start = time.perf_counter()
        for _ in range(repeats):
            refresh()
            work(system, context)
        times[stage] = (time.perf_counter() - start - baseline) / repeats * 1e6
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    grasp = PlantConfig().grasp
    rows = [
        ("hold, GravityCompensation (Python, 1 kHz)", "semi_explicit_euler",
         lambda: hold_real_time_factor(GravityCompensationHold(), "semi_explicit_euler", 1.0)),
        ("hold, InverseDynamicsController (C++)", "semi_explicit_euler",
         lambda: hold_real_time_factor(JointInverseDynamicsHold(), "semi_explicit_euler", 1.0)),
        ("hold, GravityCompensation (Python, 1 kHz)", "implicit_euler",
         lambda: hold_real_time_factor(GravityCompensationHold(), "implicit_euler", 1.0)),
        ("hold, InverseDynamicsController (C++)", "implicit_euler",
         lambda: hold_real_time_factor(JointInverseDynamicsHold(), "implicit_euler", 1.0)),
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
    print("\nWall time of each stage's work per control tick (the stage alone, inputs fixed):")
    times = stage_tick_times()
    for stage, microseconds in times.items():
        print(f"  {stage:<42} {microseconds:7.1f} us")
    total = sum(t * (2 if "per arm" in s else 1) for s, t in times.items())
    print(f"  {'all stages (2 arms)':<42} {total:7.1f} us")


if __name__ == "__main__":
    np.set_printoptions(precision=4)
    main()
