"""The paper's Lyapunov functions V₁ (11), V₂ (25), V₃ (Prop. 2) along real runs of the cascade.

Tolerances, derived (see docs/conventions.md, "The Lyapunov functions along a run"):

* **Non-increase.** Between two log samples (T = 1 ms) a V may grow by at most
  ε V_k + δ: ε = √K_p T = 0.026, the phase the fastest designed mode (10) turns in one sample
  (the held torque and the sampled wrench feed-forward act over that phase; the paper's proof
  is continuous), and δ = 6 · ½ K_p (10 nm)² = 2.1e-13, the energy of 10 nm / 10 nrad errors on
  every coordinate, below which the run's V₁ is the grasp settling. (In the hold V₁ starts at
  1.35e-9, measured: the grasp-compliance compensation on x_ir aims the hands 2 µm above the
  sagging ball at t = 0, and the ball rises by 2.0 µm in the first 0.1 s; it is 4e-17 at 0.6 s.)
* **Rates.** Over a window, ∫ V̇ dt (the output, trapezoid on the log) is compared with
  V(end) − V(start).
"""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from drake_coop.config.controllers import MotionControlOnly
from drake_coop.config.scenario import Scenario
from drake_coop.diagrams.scenario_diagram import build_diagram
from drake_coop.io.figures import LYAPUNOV_FIGURE, figure_lyapunov, has_lyapunov
from drake_coop.math.impedance import follower_law
from drake_coop.math.signals import pack_motion
from drake_coop.math.so3 import skew
from drake_coop.run import run_scenario
from drake_coop.systems.lyapunov_monitor import (
    OUTPUTS,
    energy,
    follower_of,
    lyapunov_values,
    motion_lyapunov,
    motion_lyapunov_rate,
    pose_errors,
)

KP, KV, T = 700.0, 30.0, 1e-3
EPSILON = np.sqrt(KP) * T
DELTA = 6 * 0.5 * KP * (1e-8) ** 2


def _rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = skew(axis)
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


# ---- the pure functions ---------------------------------------------------------------------

def test_pose_errors_by_hand():
    theta = 0.3
    leader = pack_motion([1.0, 2.0, 3.0], _rotation([0, 0, 1], theta),
                         [0.1, 0.2, 0.3, 0.0, 0.0, 2.0], np.zeros(6))
    e, e_dot = pose_errors(leader, [0.5, 2.0, 2.0], np.eye(3), np.zeros(6))
    # ξ = sin θ k; ξ̇ = Lᵀ ω_l = cos θ ω_l for ω_l along k (d/dt sin θ = cos θ θ̇)
    np.testing.assert_allclose(e, [0.5, 0.0, 1.0, 0.0, 0.0, np.sin(theta)], atol=1e-15)
    np.testing.assert_allclose(e_dot, [0.1, 0.2, 0.3, 0.0, 0.0, 2.0 * np.cos(theta)],
                               atol=1e-15)


def test_pose_errors_are_the_laws_errors():
    rng = np.random.default_rng(3)
    for _ in range(20):
        leader = pack_motion(rng.normal(size=3), _rotation(rng.normal(size=3), 0.5),
                             rng.normal(size=6), rng.normal(size=6))
        p, R, twist = rng.normal(size=3), _rotation(rng.normal(size=3), 0.4), rng.normal(size=6)
        acceleration, errors = np.empty(6), np.empty(12)
        follower_law(leader, p, R, twist, np.eye(6), np.eye(6), np.eye(6), np.zeros(6),
                     acceleration, errors)
        e, e_dot = pose_errors(leader, p, R, twist)
        np.testing.assert_allclose(np.r_[e, e_dot], errors, atol=1e-13)


def test_lyapunov_values_by_hand():
    dx, dx_dot = np.full(6, 0.1), np.full(6, 0.2)
    assert motion_lyapunov(dx, dx_dot, 700 * np.eye(6)) == pytest.approx(
        0.5 * 6 * 0.04 + 0.5 * 700 * 6 * 0.01)
    assert motion_lyapunov_rate(dx_dot, 30 * np.eye(6)) == pytest.approx(-30 * 6 * 0.04)
    assert energy(dx, dx_dot, 2 * np.eye(6), 3 * np.eye(6)) == pytest.approx(
        0.5 * 2 * 0.24 + 0.5 * 3 * 0.06)
    unit = np.zeros(6)
    unit[0] = 1.0
    values = lyapunov_values(
        [(unit, unit), (2 * unit, unit)],          # Δx, Δẋ
        [(unit, 3 * unit), (unit, unit)],          # Δx̃, Δx̃̇
        [5 * unit, np.zeros(6)],                   # Δh_I
        (unit, 2 * unit),                          # Δx_ocd, Δẋ_ocd
        kp=[4 * np.eye(6)] * 2, kv=[np.eye(6)] * 2,
        impedances=[(2 * np.eye(6), 0.5 * np.eye(6), 7 * np.eye(6))] * 2,
        external_impedance=(0.1 * np.eye(6), 6 * np.eye(6), 90 * np.eye(6)))
    np.testing.assert_allclose(values["V1"], [0.5 + 2, 0.5 + 8])
    np.testing.assert_allclose(values["V1_dot"], [-1, -1])
    np.testing.assert_allclose(values["V2"], [2.5 + 9 + 3.5, 8.5 + 1 + 3.5])
    np.testing.assert_allclose(values["V2_dot"], [-1 - 4.5, -1 - 0.5])
    np.testing.assert_allclose(values["V2_dot_26"], [-1 + 3 * (5 - 1.5), -1 + (0 - 0.5)])
    np.testing.assert_allclose(values["V3"], [15 + 13 + 0.2 + 45])
    np.testing.assert_allclose(values["V3_dot"], [-5.5 - 1.5 - 24])


# ---- along runs -----------------------------------------------------------------------------

def _hold() -> Scenario:
    """The paper's cell at rest: no motion, no squeeze, no contact force (commands constant)."""
    scenario = Scenario()
    scenario.task.final_position = list(
        scenario.plant.ball.initial_pose.GetDeterministicValue().translation())
    scenario.task.rotation_deg = 0.0
    scenario.task.touchdown_speed = 0.0  # no path to move along
    scenario.task.squeeze_force = 0.0
    scenario.task.contact_force = 0.0
    scenario.simulation.duration = 0.6
    return scenario


def _run(scenario):
    return run_scenario(scenario, monitor=True, analyze_final_hold=False,
                        check_path=False).logs


@pytest.fixture(scope="module")
def hold_logs():
    return _run(_hold())


@pytest.fixture(scope="module")
def paper_logs():
    return _run(Scenario())


def _window(logs, start, end):
    t = logs["time"]
    return (t >= start - 1e-9) & (t <= end + 1e-9)


def _largest_excess(V):
    """max_k (V_{k+1} − V_k − ε V_k − δ): ≤ 0 when V is non-increasing within the tolerance."""
    return float(np.max(np.diff(V, axis=0) - EPSILON * V[:-1] - DELTA))


def _integral(logs, rate, window):
    dt = np.diff(logs["time"][window])
    values = logs[rate][window]
    return np.sum(0.5 * (values[1:] + values[:-1]) * dt[:, None], axis=0)


def test_the_logs_hold_every_function(hold_logs):
    for name in OUTPUTS:
        assert name in hold_logs
    assert hold_logs["V1"].shape[1] == 2 and hold_logs["V3"].shape[1] == 1
    assert has_lyapunov(hold_logs)


@pytest.mark.parametrize("name", ["V1", "V2", "V3"])
def test_every_function_is_non_increasing_in_the_hold(hold_logs, name):
    V = hold_logs[name][_window(hold_logs, 0.0, 0.6)]
    assert _largest_excess(V) <= 0.0, np.max(np.diff(V, axis=0), axis=0)


@pytest.mark.parametrize("name", ["V1", "V2", "V3"])
def test_every_function_is_non_increasing_in_contact_with_the_commands_constant(paper_logs,
                                                                                name):
    # 0.75–1.0 s: motion ended at 0.5 s, squeeze constant since 0.2 s, contact force since 0.7 s
    V = paper_logs[name][_window(paper_logs, 0.75, 1.0)]
    assert _largest_excess(V) <= 0.0, np.max(np.diff(V, axis=0), axis=0)
    # and they decay, by more than two orders: V1 9.2e-7 -> 3.6e-9, V3 2.3e-6 -> 7.2e-9
    assert np.all(V[-1] < 1e-2 * V[0])


@pytest.mark.parametrize("value, rate", [("V2", "V2_dot"), ("V2", "V2_dot_26"),
                                         ("V3", "V3_dot")])
def test_the_rates_integrate_to_the_logged_change_in_the_hold(hold_logs, value, rate):
    # The hold's V2, V3 are the internal impedance's error energy, decaying by (12) itself: the
    # paper's rates hold to 0.2 % (the Euler step of the stage, the log's trapezoid).
    window = _window(hold_logs, 0.1, 0.6)
    change = hold_logs[value][window][-1] - hold_logs[value][window][0]
    np.testing.assert_allclose(_integral(hold_logs, rate, window), change, rtol=0.01)


@pytest.mark.parametrize("value, rate", [("V1", "V1_dot"), ("V2", "V2_dot"),
                                         ("V3", "V3_dot")])
def test_the_rates_depart_from_the_logged_change_in_contact(paper_logs, value, rate):
    # Where the motion error (10) dominates, the paper's −Δẋᵀ K_v Δẋ is not the sampled loop's
    # rate: over each 50 ms of 0.75–1.0 s ∫ V̇ is 0.83–1.40 of the logged decrease (measured; over
    # the whole 0.75–1.0 s the departures happen to cancel, 0.99). Right in scale, not in value
    # (docs/conventions.md explains it).
    ratios = []
    for start in np.arange(0.75, 0.99, 0.05):
        window = _window(paper_logs, start, start + 0.05)
        change = paper_logs[value][window][-1] - paper_logs[value][window][0]
        ratios.append(_integral(paper_logs, rate, window) / change)
    ratios = np.array(ratios)
    print(f"{rate}: ∫V̇ / ΔV per 50 ms = {ratios.ravel()}")
    assert np.all((0.5 < ratios) & (ratios < 2.0)), ratios
    assert np.abs(ratios - 1.0).max() > 0.2, ratios


def test_the_motion_error_grows_while_the_paper_rate_says_it_decays(paper_logs):
    # 0–0.25 s: commanded motion and squeeze ramp (the commands are not constant); V1 grows
    # from 1.3e-9 to 5.7e-6 while ∫ V̇₁ = −5.0e-5: (10) does not hold in the sampled,
    # compliant loop while it is driven.
    window = _window(paper_logs, 0.0, 0.25)
    V = paper_logs["V1"][window]
    assert np.all(V[-1] - V[0] > 1e-6)
    assert np.all(_integral(paper_logs, "V1_dot", window) < 0.0)


def test_26_and_31_differ_by_the_internal_wrench_power(hold_logs, paper_logs):
    # (31) drops Δx̃̇ᵀ Δh_I, which (26) keeps: small against the rates themselves.
    for logs, window in ((hold_logs, _window(hold_logs, 0.1, 0.6)),
                         (paper_logs, _window(paper_logs, 0.75, 1.0))):
        difference = np.abs(logs["V2_dot_26"][window] - logs["V2_dot"][window]).max()
        assert difference < 0.01 * np.abs(logs["V2_dot"][window]).max()


def test_the_monitor_is_the_cascades_only():
    scenario = Scenario()
    scenario.controller = MotionControlOnly()
    built = build_diagram(scenario, monitor=True)
    assert built.monitor is None
    assert not any(name in built.loggers for name in OUTPUTS)


def test_the_figure_draws_the_functions(paper_logs, tmp_path):
    from drake_coop.results import RunResult

    result = RunResult(scenario=Scenario(), status="met", error=None, simulated_time=1.0,
                       wall_time=1.0, logs=paper_logs, summary={}, replay_html=None)
    figure = figure_lyapunov(result)
    assert len(figure.axes) == 2
    figure.savefig(tmp_path / LYAPUNOV_FIGURE)
    assert (tmp_path / LYAPUNOV_FIGURE).stat().st_size > 20_000


def test_the_monitors_motion_errors_are_the_motion_controllers():
    from pydrake.systems.analysis import Simulator

    built = build_diagram(Scenario(), monitor=True)
    simulator = Simulator(built.diagram)
    simulator.Initialize()
    simulator.AdvanceTo(0.0205)
    root = simulator.get_context()
    motion, _, _, _ = built.monitor.errors(built.monitor.GetMyContextFromRoot(root))
    for i, arm in enumerate(built.cell.model.arms):
        controller = built.controller.stages[f"{arm.name}/motion_controller"]
        _, errors = controller.task_space_input(controller.GetMyContextFromRoot(root))
        np.testing.assert_allclose(np.r_[motion[i][0], motion[i][1]], errors, atol=1e-15)


def test_the_monitors_kernel_is_the_numpy_definition():
    """The monitor computes its outputs with one compiled kernel; at random errors and gains it
    gives what lyapunov_values of pose_errors gives."""
    from drake_coop.systems.lyapunov_monitor import _monitor_values

    rng = np.random.default_rng(3)

    def motion():
        m = np.zeros(24)
        m[:3] = rng.normal(size=3)
        m[3:12] = RotationMatrix(RollPitchYaw(rng.normal(size=3) * 0.3)).matrix().reshape(-1)
        m[12:18] = rng.normal(size=6)
        return m

    def spd():
        A = rng.normal(size=(6, 6))
        return A @ A.T + 6 * np.eye(6)

    count = 2
    poses = np.array([
        np.hstack([RotationMatrix(RollPitchYaw(rng.normal(size=3) * 0.3)).matrix(),
                   rng.normal(size=(3, 1))]) for _ in range(count)])
    twists = rng.normal(size=(count, 6))
    references = np.array([motion() for _ in range(count)])
    desired = np.array([motion() for _ in range(count)])
    split, desired_internal = rng.normal(size=6 * count + 6), rng.normal(size=6 * count)
    commanded, object_motion = motion(), motion()
    gains = np.array([[spd(), spd()] for _ in range(count)])
    impedances = np.array([[spd(), spd(), spd()] for _ in range(count)])
    external = np.array([spd(), spd(), spd()])
    values = np.empty(5 * count + 2)
    _monitor_values(poses, twists, references, desired, split, desired_internal, commanded,
                    object_motion, gains, impedances, external, values)
    motion_errors = [pose_errors(references[i], poses[i][:, 3], poses[i][:, :3], twists[i])
                     for i in range(count)]
    internal_errors = [pose_errors(desired[i], *follower_of(references[i])) for i in range(count)]
    wrench_errors = [split[6 * i:6 * i + 6] - desired_internal[6 * i:6 * i + 6]
                     for i in range(count)]
    expected = lyapunov_values(
        motion_errors, internal_errors, wrench_errors,
        pose_errors(commanded, *follower_of(object_motion)),
        kp=list(gains[:, 0]), kv=list(gains[:, 1]), impedances=[tuple(m) for m in impedances],
        external_impedance=tuple(external))
    for k, name in enumerate(("V1", "V1_dot", "V2", "V2_dot", "V2_dot_26")):
        np.testing.assert_allclose(values[count * k:count * (k + 1)], expected[name],
                                   rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(values[5 * count:], np.concatenate([expected["V3"],
                                                                   expected["V3_dot"]]),
                               rtol=1e-12, atol=1e-12)
