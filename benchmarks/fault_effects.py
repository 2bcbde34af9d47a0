"""What each fault does to the paper's task under the cascade (prints a markdown table).

    .venv/bin/python benchmarks/fault_effects.py

Each row runs the paper's scenario (1 s, the cascade) with one fault of ``faults`` set, and
reports the status, what missed, and the figures of merit: the object's position error (free /
contact phase), each arm's largest internal force error and the contact force over the last
50 ms (the true wrenches: the run is judged by the truth, not by the faulty sensors).
"""

from drake_coop.config.scenario import Scenario
from drake_coop.errors import ConfigError
from drake_coop.run import run_scenario

#: (label, faults group, field, value)
CASES = [
    ("none", None, None, None),
    ("sensor noise 0.05 N, 0.005 N m (σ)", "sensors", "noise", (0.05, 0.005)),
    ("sensor bias 0.5 N along x_A", "sensors", "bias_force_N", [0.5, 0.0, 0.0]),
    ("sensor drift 0.5 N/s along z_A", "sensors", "drift_force_N_per_s", [0.0, 0.0, 0.5]),
    ("sensor quantization 0.05 N", "sensors", "quantization_force_N", 0.05),
    ("sensor drop-outs 20 Hz × 5 ticks", "sensors", "dropout", (20.0, 5)),
    ("control delay 1 tick", "actuation", "delay_ticks", 1),
    ("control delay 3 ticks", "actuation", "delay_ticks", 3),
    ("torque rate limit 200 N m/s", "actuation", "torque_rate_limit_Nm_per_s", 200.0),
    ("model: ball mass × 1.5", "model", "ball_mass_scale", 1.5),
    ("model: grasp points 2 mm up", "model", "grasp_point_offset_mm", [0.0, 0.0, 2.0]),
    ("model: link masses × 1.1", "model", "link_mass_scale", 1.1),
    ("model: surface 2 mm higher", "model", "surface_height_offset_m", 0.002),
]


def _scenario(group, field, value) -> Scenario:
    scenario = Scenario()
    if group is None:
        return scenario
    faults = getattr(scenario.faults, group)
    if field == "noise":
        faults.noise_force_N, faults.noise_moment_Nm = value
    elif field == "dropout":
        faults.dropout_rate_hz, faults.dropout_ticks = value
    else:
        setattr(faults, field, value)
    return scenario


def main() -> None:
    print("| fault | status | missed | position error free / contact (m) | internal force error "
          "(N) | contact force (N; 5 commanded) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for label, group, field, value in CASES:
        try:
            result = run_scenario(_scenario(group, field, value), analyze_final_hold=False)
        except ConfigError as refusal:
            print(f"| {label} | refused | {refusal} | | | |")
            continue
        free, contact = result.summary["free"], result.summary["contact"]
        missed = ", ".join(result.summary["missed"]) or "–"
        print(f"| {label} | {result.status} | {missed} | {free['object_position_error_m']:.2e} / "
              f"{contact['object_position_error_m']:.2e} | "
              f"{max(contact['internal_force_error_N']):.3g} | "
              f"{contact['contact_force_min_N']:.3f}–{contact['contact_force_N']:.3f} |")


if __name__ == "__main__":
    main()
