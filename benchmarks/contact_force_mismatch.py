"""The commanded contact force when the surface is not the controller's model (prints a markdown
table): the paper's cascade (``contact_force_correction: none``) against ``adaptive``.

    .venv/bin/python benchmarks/contact_force_mismatch.py

Each row runs the paper's scenario with the real surface ``scale`` × 1e4 N/m while the cascade's
environment model stays at 1e4 N/m, and reports the contact force over the last 50 ms (5 N
commanded), the stiffness estimate at the end, the status, and the one-tick spectral radius held
in contact at the end.
"""

from drake_coop.config.scenario import Scenario
from drake_coop.run import run_scenario

SCALES = (0.3, 0.5, 1.0, 2.0, 3.0)


def main() -> None:
    print("| real surface (N/m) | correction | contact force (N) | Ŝ_env at the end (N/m) | "
          "status | ρ in contact |")
    print("| --- | --- | --- | --- | --- | --- |")
    for scale in SCALES:
        for correction in ("none", "adaptive"):
            scenario = Scenario()
            scenario.plant.environment.stiffness = 1e4 * scale
            scenario.controller.contact_force_correction = correction
            result = run_scenario(scenario)
            contact = result.summary["contact"]
            estimate = result.logs.get("environment_stiffness_estimate")
            shown = "–" if estimate is None else f"{estimate[-1, 0]:.0f}"
            print(f"| {1e4 * scale:g} | {correction} | {contact['contact_force_min_N']:.3f}–"
                  f"{contact['contact_force_N']:.3f} | {shown} | {result.status} | "
                  f"{result.summary['closed_loop_spectral_radius_final']:.4f} |")


if __name__ == "__main__":
    main()
