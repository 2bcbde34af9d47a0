"""benchmarks/speed_benchmark.py --json --quick prints one JSON object with every figure.

A behaviour test of the benchmark script (its keys, its numbers finite and, where they are not
differences of two timings, positive), not of the speed: no figure is compared with a goal or a
time.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "speed_benchmark.py"

ARMS = ("cascade_2_arms", "cascade_3_arms", "cascade_4_arms")
HOLDS = ("cxx_inverse_dynamics_hold", "python_gravity_compensation_hold", "plant_alone")
STAGES = ("CommandedTask", "ExternalImpedance", "ObjectToEndEffectors", "SqueezeDeflection",
          "GraspComplianceCompensation (x_ir; x_id for the logs)",
          "InternalWrenchEstimator", "InternalImpedance (per arm)", "MotionController (per arm)",
          "ForceTorqueSensors (all arms)", "WrenchRateShares")
PHASES = ("prepare_run", "prepare_run/build_diagram", "prepare_run/build_diagram/add_cell (plant)",
          "prepare_run/build_diagram/feasibility IK (task path)",
          "prepare_run/integrator step derivation", "prepare_run/initial rho check",
          "prepare_run/end-of-motion rho check", "simulation (Simulator.AdvanceTo)",
          "final hold rho check", "collect logs (+ derived signals)",
          "summary (figures of merit)")
INSTRUMENTED = ("process_s", "interpreter_start_s", "imports_s", "run_scenario_s",
                "simulation_s", "around_simulation_s", "write_data_s", "figures_s", "commit_s",
                "cli_rest_s")
GOALS = ("paper_real_time_factor", "three_arms_real_time_factor", "ratio_cascade_to_cxx_hold",
         "around_run_warm_s", "cold_drake_coop_run_s")


def _positive(value) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value) and value > 0


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


def test_the_quick_json_holds_every_figure():
    done = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--json"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    measured = json.loads(done.stdout)  # stdout is the JSON object and nothing else

    assert measured["config"]["quick"] is True and measured["config"]["repeats"] == 1
    assert measured["refused"] == {}
    for key in ARMS:
        assert _positive(measured["real_time_factor"][key]), key
    for key in ARMS + HOLDS:
        assert _positive(measured["us_per_tick"][key]), key
        assert measured["steps_per_tick"][key] >= 1, key
    for key in ("2_to_3", "3_to_4"):
        assert _finite(measured["cost_per_added_arm_us_per_tick"][key]), key
    assert _positive(measured["ratio_cascade_to_cxx_hold"])
    assert _positive(measured["ratio_cascade_to_python_hold"])
    assert set(measured["stages_us_per_tick"]) == set(STAGES)
    for stage, microseconds in measured["stages_us_per_tick"].items():
        # A stage's time is a difference (its tick minus the re-fixing of its input, measured
        # alone): on a loaded machine a stage cheaper than the noise can come out below zero.
        assert _finite(microseconds), stage
    assert _positive(measured["stages_total_us_per_tick"])
    assert _finite(measured["residual_us_per_tick"])

    around = measured["around_run"]
    for key in ("total_s", "run_scenario_s", "simulation_s"):
        assert _positive(around[key]), key
    assert around["status"] in ("met", "missed")
    for phase in PHASES:
        assert _positive(around["phases_s"][phase]), phase
    for phase, seconds in around["phases_s"].items():
        assert _finite(seconds) and seconds >= 0, phase
    top = [s for path, s in around["phases_s"].items() if "/" not in path]
    assert math.isclose(sum(top), around["run_scenario_s"], rel_tol=1e-9)

    cold = measured["cold"]
    for key in ("drake_coop_run_s", "import_drake_coop_run_s"):
        assert _positive(cold[key]), key
    assert cold["import_drake_coop_run_bytecode_s"] is None  # not measured with --quick
    assert set(cold["recompiled_numba"]) == {"drake_coop_run", "instrumented"}
    assert cold["recompiled_numba"]["drake_coop_run"] == 0  # not run with --quick
    assert cold["recompiled_numba"]["instrumented"] in (0, 1)
    for key in INSTRUMENTED:
        assert _positive(cold["instrumented"][key]), key

    assert set(measured["goals"]) == set(GOALS)
    for name, goal in measured["goals"].items():
        assert _positive(goal["goal"]) and _positive(goal["measured"]), name
        assert goal["met"] in (True, False), name
        assert goal["met"] == (goal["measured"] >= goal["goal"] if goal["sense"] == ">="
                               else goal["measured"] <= goal["goal"]), name
