"""Benchmark: the cell's plant alone on its two formulations, at two grasp stiffnesses.

    .venv/bin/python benchmarks/formulation_benchmark.py [--seconds 0.5] [--repeats 2]

The paper's cell held by constant torques (each arm's gravity torques at its initial
configuration: no controller) is simulated for ``--seconds`` on the continuous formulation (at
the fixed step :func:`~drake_coop.diagrams.integration.grasp_simulator_config` derives from its
fastest mode) and on the discrete one (SAP at 1 ms, the sensors as hexapods of constraints), with
the paper's 2.5e5 N/m sensors and with 1e7 N/m ones, interleaved, ``--repeats`` times. It prints
each one's step and µs of wall time per simulated ms (the best of the repeats), and the ratios
continuous / discrete.
"""

import argparse
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_coop.config.plant import PlantConfig, continuous_formulation, discrete_formulation
from drake_coop.diagrams.cell import add_cell
from drake_coop.diagrams.integration import grasp_simulator_config


def held_cell(formulation, stiffness: float):
    """The cell of ``formulation`` and grasp ``stiffness`` (N/m; rotational: × (0.1 m)²) under
    constant gravity torques, and its simulator configuration."""
    config = PlantConfig()
    config.formulation = formulation
    config.grasp.translational_stiffness = stiffness
    config.grasp.rotational_stiffness = stiffness * 0.01
    builder = DiagramBuilder()
    cell = add_cell(builder, config)
    for i, arm in enumerate(cell.arms):
        arm.model.set_state(arm.initial_positions, np.zeros(arm.model.num_joints))
        source = builder.AddSystem(ConstantVectorSource(arm.model.gravity_torques()))
        builder.Connect(source.get_output_port(), cell.actuation_input_port(i))
    diagram = builder.Build()
    return diagram, grasp_simulator_config(diagram, 1e-3)


def cost(formulation, stiffness: float, seconds: float) -> tuple[float, float]:
    """(step in s, µs of wall time per simulated ms) of one held simulation."""
    diagram, simulator_config = held_cell(formulation, stiffness)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(simulator_config, simulator)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(seconds)
    return simulator_config.max_step_size, (time.perf_counter() - start) / seconds * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=0.5)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    formulations = {"continuous": continuous_formulation(), "discrete": discrete_formulation()}
    best: dict[tuple[str, float], tuple[float, float]] = {}
    for _ in range(args.repeats):
        for stiffness in (2.5e5, 1e7):
            for name, formulation in formulations.items():
                step, micros = cost(formulation, stiffness, args.seconds)
                key = (name, stiffness)
                best[key] = (step, min(micros, best.get(key, (step, np.inf))[1]))
    for (name, stiffness), (step, micros) in best.items():
        print(f"{name:10s} grasp {stiffness:7.1e} N/m: step {step * 1e6:6.1f} us, "
              f"{micros:6.0f} us per simulated ms")
    for stiffness in (2.5e5, 1e7):
        ratio = best[("continuous", stiffness)][1] / best[("discrete", stiffness)][1]
        print(f"continuous / discrete at {stiffness:.1e} N/m: {ratio:.2f}")


if __name__ == "__main__":
    main()
