"""Grasp stiffness × controller rate study of the paper scenario (prints a markdown table).

    .venv/bin/python benchmarks/grasp_study.py

Each row runs the paper's scenario with one grasp stiffness (rotational = translational × (0.1 m)²,
damping ratio 0.2), one controller rate, and the grasp compliance compensation on or off, and
reports the acceptance figures of the contact phase (largest over its last 50 ms), the closed
loop's spectral radius at the start, the integrator step and the real-time factor.
"""

from drake_coop.config.scenario import Scenario
from drake_coop.errors import ConfigError
from drake_coop.run import run_scenario

CASES = [
    # (translational stiffness N/m, rate Hz, compensation)
    (1e5, 1000, False), (1e5, 1000, True),
    (2.5e5, 1000, False), (2.5e5, 1000, True),
    (1e6, 1000, False), (1e6, 1000, True),
    (1e7, 1000, True),
    (2.5e5, 2000, True), (1e6, 2000, True),
]


def main() -> None:
    print("| grasp k_t (N/m) | rate | compensation | position err (m) | orientation err (rad) "
          "| internal force err (N) | contact force (cmd 5 N) | ρ | step (µs) | real-time factor |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for stiffness, rate, compensate in CASES:
        scenario = Scenario()
        scenario.plant.grasp.translational_stiffness = stiffness
        scenario.plant.grasp.rotational_stiffness = stiffness * 0.01
        scenario.controller.rate = float(rate)
        scenario.controller.compensate_grasp_compliance = compensate
        head = f"| {stiffness:.1e} | {rate / 1000:g} kHz | {'on' if compensate else 'off'} "
        try:
            result = run_scenario(scenario)
        except ConfigError as error:
            print(head + f"| refused: {error} |||||||")
            continue
        summary = result.summary
        contact = summary.get("contact")
        if result.status == "failed" or contact is None:
            print(head + f"| failed: {result.error} |||||||")
            continue
        print(head + f"| {contact['object_position_error_m']:.1e} "
              f"| {contact['object_orientation_error_rad']:.1e} "
              f"| {max(contact['internal_force_error_N']):.1e} "
              f"| {contact['contact_force_min_N']:.3f}–{contact['contact_force_N']:.3f} N "
              f"| {summary['closed_loop_spectral_radius']:.4f} "
              f"| {summary['integrator']['step_s'] * 1e6:.0f} "
              f"| {summary['real_time_factor']:.2f} |", flush=True)


if __name__ == "__main__":
    main()
