"""Plant benchmark: real-time factor of the cell holding the ball for 1 s, several ways, one run.

    .venv/bin/python benchmarks/plant_benchmark.py [--duration 1.0] [--repeats 3]

Rows: the holding controller (drake_coop's Python ``GravityCompensation`` at 1 kHz, or Drake's
C++ ``InverseDynamicsController``) × the integrator (semi-explicit Euler with the step from the
plant's fastest mode, the default; implicit Euler with error control, steps <= 1 ms). Each figure
is the best of ``--repeats`` runs of simulated time / wall time of ``AdvanceTo`` alone; the ratio
column is relative to the first row, measured in this same run.
"""

import argparse
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drake_coop.config import PlantConfig
from drake_coop.diagrams import build_hold_diagram
from drake_coop.integration import grasp_simulator_config


def real_time_factor(controller: str, scheme: str, duration: float) -> tuple[float, int, float]:
    hold = build_hold_diagram(PlantConfig(), controller)
    config = grasp_simulator_config(hold.diagram, 1e-3, scheme)
    simulator = Simulator(hold.diagram)
    ApplySimulatorConfig(config, simulator)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - start
    steps = simulator.get_integrator().get_num_steps_taken()
    plant_context = hold.cell.plant.GetMyContextFromRoot(simulator.get_context())
    drift = np.linalg.norm(
        hold.cell.ball.EvalPoseInWorld(plant_context).translation()
        - hold.cell.initial_state.ball_pose.translation())
    return duration / wall, steps, drift


def gravity_compensation_tick_us(repeats: int = 2000) -> float:
    """Mean wall time of one GravityCompensation update (one arm, with its sensor read), µs.

    The plant state changes before every update, as in a run, so nothing is served from cache.
    """
    hold = build_hold_diagram(PlantConfig())
    context = hold.diagram.CreateDefaultContext()
    plant = hold.cell.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    q = plant.GetPositions(plant_context)
    system = hold.diagram.GetSubsystemByName("arm1_gravity_compensation")
    system_context = system.GetMyContextFromRoot(context)
    start = time.perf_counter()
    for k in range(repeats):
        q[0] += 1e-12 if k % 2 else -1e-12
        plant.SetPositions(plant_context, q)
        system.EvalUniquePeriodicDiscreteUpdate(system_context)
    return (time.perf_counter() - start) / repeats * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rows = [
        ("gravity_compensation", "semi_explicit_euler"),
        ("inverse_dynamics", "semi_explicit_euler"),
        ("gravity_compensation", "implicit_euler"),
        ("inverse_dynamics", "implicit_euler"),
    ]
    print(f"Cell holding the ball for {args.duration} s (paper defaults, grasp 1e6 N/m), "
          f"best of {args.repeats}")
    print(f"{'controller':<22} {'integrator':<20} {'real-time factor':>16} {'ratio':>6} "
          f"{'steps':>7} {'ball drift (m)':>15}")
    baseline = None
    for controller, scheme in rows:
        results = [real_time_factor(controller, scheme, args.duration)
                   for _ in range(args.repeats)]
        rtf, steps, drift = max(results)
        baseline = baseline or rtf
        print(f"{controller:<22} {scheme:<20} {rtf:>15.2f}x {rtf / baseline:>6.2f} "
              f"{steps:>7d} {drift:>15.2e}")
    print(f"GravityCompensation update (one arm, incl. its sensor read): "
          f"{gravity_compensation_tick_us():.0f} us per tick")


if __name__ == "__main__":
    main()
