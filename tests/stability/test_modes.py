"""The closed loop's modes, measured from its one-period map, against the modes the gains design:
the motion error dynamics (10), the internal impedance (23)–(24), the external impedance (21)."""

import numpy as np
import pytest

from drake_coop.config.controllers import controller_names, default_config
from drake_coop.config.scenario import Scenario
from drake_coop.diagrams.controllers import lookup
from drake_coop.diagrams.controllers.base import DesignedMode
from drake_coop.stability.modes import closed_loop_poles, find_mode, pole_pairs


def test_pole_pairs_recover_a_pair_and_a_split_double_pole():
    omega, zeta = 26.458, 0.567
    s = -zeta * omega + 1j * omega * np.sqrt(1 - zeta**2)
    poles = np.array([s, s.conjugate(), -26.753, -38.105])
    pairs = pole_pairs(poles)
    assert any(abs(f - omega) < 1e-9 and abs(z - zeta) < 1e-9 for f, z, _ in pairs)
    mode = find_mode(poles, DesignedMode("external", 31.42, 1.0))
    assert mode.frequency == pytest.approx(np.sqrt(26.753 * 38.105))
    assert mode.damping_ratio == pytest.approx((26.753 + 38.105) / (2 * mode.frequency))


@pytest.fixture(scope="module")
def initial_poles():
    return closed_loop_poles(Scenario())


def test_every_designed_mode_is_found_within_5_percent(initial_poles):
    """At the paper's initial hold (measured): the motion error 26.66–26.98 rad/s, ζ 0.560–0.568
    for √700 = 26.46, 0.567; the internal impedance two real poles 9.08 and 11.12 rad/s (ω 10.05,
    ζ 1.005 for 10, 1); the external impedance 26.75 and 38.11 rad/s (ω 31.93, ζ 1.016 for
    31.42, 1.00: the sampled semi-implicit step of (16) splits its double pole)."""
    config = Scenario().controller
    modes = lookup(config).designed_modes(config)
    assert {mode.name for mode in modes} == {"motion error (10)",
                                             "internal impedance (23)-(24)",
                                             "external impedance (21)"}
    for designed in modes:
        measured = find_mode(initial_poles, designed)
        frequency_error, damping_error = measured.relative_errors()
        assert frequency_error < 0.05 and damping_error < 0.05, measured


def test_out_of_contact_the_normal_direction_follows_eq_21_too(initial_poles):
    """The external impedance's difference (20) is two-sided, so at the initial hold (5 cm above
    the surface) all six directions of (16), the normal one included, are (21): each of its two
    sampled real poles (26.75 and 38.11 rad/s, measured) six times over. With a one-sided model
    the normal direction ran with S_o = 1e4 + 98.7 against D_o = 0.1 instead (318 rad/s
    designed, 325 measured, ζ ≈ 0.11): no such mode is left below the grasp's sensors, which
    ring at 0.47–1.8 krad/s."""
    external = find_mode(initial_poles, DesignedMode("external", 31.42, 1.0))
    for pole in external.poles:
        assert np.sum(np.abs(initial_poles - pole) < 1e-3 * abs(pole)) == 6, pole
    oscillating = initial_poles[np.abs(initial_poles.imag) > 1.0]
    assert not np.any((np.abs(oscillating) > 100.0) & (np.abs(oscillating) < 450.0))
    assert max(abs(initial_poles)) > 400.0


def test_the_held_loops_modes_are_its_checks_radius_and_name_its_states():
    """At the paper's initial hold: the radius is the run's own check's, bit for bit; the
    dominant mode's |μ| is that radius, its eigenvector scaled to a largest component of 1;
    every tangent coordinate has one name, a plant's by Drake's state name, a stage's by the
    stage and its entry, a rotation as the turn about an axis."""
    from drake_coop.diagrams.scenario_diagram import build_diagram
    from drake_coop.stability.holds import rest_radius
    from drake_coop.stability.modes import format_modes, held_loop_modes

    found = held_loop_modes(Scenario(), "initial", count=2, components=4)
    assert found.radius == rest_radius(build_diagram(Scenario()))
    assert found.coordinates == 98 and len(found.modes) == 2
    first = found.modes[0]
    assert abs(first.multiplier) == pytest.approx(found.radius, abs=1e-15)
    assert first.pole == pytest.approx(np.log(first.multiplier) * 1000.0)
    assert abs(first.components[0][1]) == pytest.approx(1.0)
    assert [abs(c) for _, c in first.components] == sorted(
        (abs(c) for _, c in first.components), reverse=True)
    text = format_modes(found)
    assert text.startswith("the loop held at the initial hold (t = 0): 98 coordinates, "
                           "one-tick spectral radius 0.990952")
    assert first.components[0][0] in text


def _coordinate_names(scenario: Scenario) -> list[str]:
    from drake_coop.diagrams.integration import resolve_simulator_config
    from drake_coop.diagrams.scenario_diagram import build_diagram
    from drake_coop.stability.multipliers import PeriodMap, primed_context

    built = build_diagram(scenario)
    period = built.controller.period
    config = resolve_simulator_config(built.diagram, period, scenario.simulation.simulator,
                                      context=built.create_context())
    return PeriodMap(built.diagram, primed_context(built.diagram, config), period,
                     config).coordinate_names()


def test_a_period_maps_coordinates_are_named_once_each():
    names = _coordinate_names(Scenario())
    assert len(names) == 98 and len(set(names)) == 98
    for name in ("arm1::arm_wrist_pitch_q", "arm1_motion_controller.τ_6",
                 "arm2_internal_impedance.ω_y", "external_impedance.p_z",
                 "external_impedance.R turn x", "ball turn z"):
        assert name in names, name
    assert not any(name.startswith("[") for name in names)


@pytest.mark.parametrize("controller", controller_names())
def test_every_controllers_coordinates_have_names_of_their_own(controller):
    """A system nested in a diagram (Drake's inverse-dynamics controller's pid) is named by its
    path, so two arms' are told apart."""
    names = _coordinate_names(Scenario(controller=default_config(controller)))
    assert len(set(names)) == len(names)
    assert not any(name.startswith("[") for name in names)


def test_the_overwritten_states_give_no_mode_and_a_final_hold_is_taken_at_a_tick():
    from drake_coop.stability.modes import held_loop_modes

    every = held_loop_modes(Scenario(controller=default_config("MotionControlOnly")),
                            count=200)
    assert every.modes and all(np.isfinite(mode.pole) for mode in every.modes)
    assert all(np.isfinite(abs(c)) for mode in every.modes for _, c in mode.components)
    short = Scenario()
    short.simulation.duration, short.simulation.path_checks = 0.4, 0
    between = held_loop_modes(short, "final", 0.3004, count=1)
    at_tick = held_loop_modes(short, "final", 0.3, count=1)
    assert between.where == "the run's state at t = 0.3 s"
    assert between.radius == at_tick.radius


@pytest.mark.parametrize("options, message", [
    (["--hold", "path"], "--hold path: give --time"),
    (["--count", "0"], "--count = 0: must be within [1, 50]"),
    (["--time", "nan", "--hold", "final"], "--time = nan: must be a finite time"),
    (["--time", "5", "--hold", "final"], "--time = 5: must be within [0, simulation.duration"),
    (["--time", "0.3"], "--time: only --hold path or final takes a time, not --hold initial"),
    (["--set", "plant.ball.mass=-1"], "plant.ball.mass = -1"),
    (["--hold", "final", "--time", "0.05",
      "--set", "controller.motion.kp=[1e9,1e9,1e9,1e9,1e9,1e9]"],
     "hold = final: the run of HeckCascade fails before it gets there: arm1_motion_controller"),
])
def test_drake_coop_modes_refuses_bad_input_in_one_line(capsys, options, message):
    from drake_coop.cli import EXIT_BAD_INPUT, main

    assert main(["modes", *options]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
