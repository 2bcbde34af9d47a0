"""The closed loop's modes against the designed ones (prints a markdown table, draws a figure).

    .venv/bin/python benchmarks/closed_loop_modes.py [--figure docs/figures/closed_loop_modes.png]

The one-period map of the paper's diagram is linearized (:mod:`drake_coop.stability.multipliers`)
at the initial hold (free motion, at rest) and at the end of the paper's task (in contact, 10 N
squeeze, 5 N contact force); its multipliers μ become continuous-time poles s = ln μ / T. For
each mode the gains design (the registry entry's ``designed_modes``)
the nearest pole pair is reported, and the slowest poles at each instant.
"""

import argparse
from pathlib import Path

import numpy as np

from drake_coop.config.scenario import Scenario
from drake_coop.diagrams.controllers import lookup
from drake_coop.io import style
from drake_coop.stability.modes import closed_loop_poles, find_mode


def _designed_modes():
    """The modes the paper's cascade designs (its registry entry's ``designed_modes``)."""
    config = Scenario().controller
    return lookup(config).designed_modes(config)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figure", help="save the s-plane figure here")
    args = parser.parse_args()
    instants = {"initial hold (t = 0)": closed_loop_poles(Scenario()),
                "in contact (t = 1 s)": closed_loop_poles(Scenario(), 1.0)}
    print("| mode | designed ω (rad/s), ζ | " + " | ".join(
        f"{name}: ω, ζ" for name in instants) + " |")
    print("| --- | --- | " + " | ".join("---" for _ in instants) + " |")
    for designed in _designed_modes():
        cells = []
        for poles in instants.values():
            mode = find_mode(poles, designed)
            cells.append(f"{mode.frequency:.2f}, {mode.damping_ratio:.3f}")
        print(f"| {designed.name} | {designed.frequency:.2f}, {designed.damping_ratio:.3f} | "
              + " | ".join(cells) + " |")
    for name, poles in instants.items():
        slowest = sorted(poles, key=abs)[:4]
        print(f"\nslowest poles, {name}: " + ", ".join(f"{s.real:.3f}{s.imag:+.3f}j"
                                                      for s in slowest))
    if args.figure:
        figure, [axes] = style.new_figure(4.6, left=0.8, right=2.1, top=0.55, bottom=0.6)
        for (name, poles), marker in zip(instants.items(), ("o", "x"), strict=True):
            shown = poles[(np.abs(poles) < 60) & (poles.imag >= 0)]
            if marker == "o":
                axes.scatter(shown.real, shown.imag, marker=marker, s=60, label=name,
                             facecolors="none", edgecolors=style.ARM_COLORS[0])
            else:
                axes.scatter(shown.real, shown.imag, marker=marker, label=name,
                             color=style.AXIS_COLORS[1])
        for designed in _designed_modes():
            w, z = designed.frequency, designed.damping_ratio
            s = -z * w + 1j * w * np.sqrt(max(0.0, 1.0 - z**2))
            axes.scatter([s.real], [s.imag], marker="*", s=140, color="k")
            axes.annotate(designed.name, (s.real, s.imag), textcoords="offset points",
                          xytext=(6, 6), fontsize=style.NOTE_SIZE)
        axes.scatter([], [], marker="*", s=80, color="k", label="designed modes")
        axes.set_xlabel(style.label("Re s", "rad/s"))
        axes.set_ylabel(style.label("Im s", "rad/s"))
        axes.set_title("closed-loop poles s = ln μ / T (|s| < 60 rad/s) and the designed modes")
        axes.set_aspect("equal", adjustable="datalim")
        style.legend_outside(axes)
        style.finish(figure)
        path = Path(args.figure)
        style.save_figure(figure, path, path.suffix.lstrip(".") or style.DEFAULT_FORMAT)

if __name__ == "__main__":
    main()
