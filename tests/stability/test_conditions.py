"""``drake-coop check``: the paper's conditions (drake_coop/stability/conditions.py) and the CLI's
exit codes."""

import math

import numpy as np
import pytest

from drake_coop.cli import main
from drake_coop.config.scenario import Scenario, scenario_yaml, three_arm_scenario
from drake_coop.math.cooperative_kinematics import object_jacobian
from drake_coop.math.so3 import skew
from drake_coop.stability import conditions as C


def _random_spd(rng, size=6):
    A = rng.normal(size=(size, size))
    return A @ A.T + size * np.eye(size)


def _rotation(rng):
    axis = rng.normal(size=3)
    return C._rotation(axis, rng.uniform(0.1, 3.0))


def test_gamma_psi_without_coupling_is_the_hand_computed_case():
    # S_ic = 0, S_1t = S_2t = s I, S_iα = a_i I: (44) gives Γ = (s/2) Λ(d), rank 2 (Λ(d) d = 0),
    # (45) gives Ψ = (a_1 + a_2) I; d = R_1r p_12^1.
    s, a1, a2 = 4.0, 1.0, 3.0
    S1 = np.diag([s] * 3 + [a1] * 3)
    S2 = np.diag([s] * 3 + [a2] * 3)
    R = C._rotation([0.0, 0.0, 1.0], math.pi / 2)
    p = np.array([0.2, 0.0, 0.0])
    d = R @ p
    gamma, psi = C.lemma3_gamma_psi(S1, S2, R, p)
    np.testing.assert_allclose(gamma, (s / 2) * skew(d), atol=1e-12)
    np.testing.assert_allclose(psi, (a1 + a2) * np.eye(3), atol=1e-12)
    assert np.linalg.matrix_rank(gamma) == 2
    margins = C.lemma3_margins(S1, S2, R, p)
    assert margins["gamma_rank"] == 2 and margins["psi_rank"] == 3


def test_gamma_psi_with_coupling_is_the_hand_computed_case():
    # S_1t = S_2t = I, S_1c = c I, S_2c = 0, S_iα = I: A = c I − Λ(d), Γ = −A / 2 (regular:
    # det(c I − Λ(d)) = c (c² + |d|²)), Ψ = 2 I − c Λ(d) − (c / 2) A.
    c = 0.5
    S1 = np.eye(6)
    S1[:3, 3:] = c * np.eye(3)
    S1[3:, :3] = c * np.eye(3)
    S2 = np.eye(6)
    R, p = np.eye(3), np.array([0.0, 0.2, 0.0])
    lam = skew(p)
    A = c * np.eye(3) - lam
    gamma, psi = C.lemma3_gamma_psi(S1, S2, R, p)
    np.testing.assert_allclose(gamma, -A / 2, atol=1e-12)
    np.testing.assert_allclose(psi, 2 * np.eye(3) - c * lam - (c / 2) * A, atol=1e-12)
    assert np.isclose(np.linalg.det(-2 * gamma), c * (c**2 + p @ p))


def test_gamma_psi_satisfy_eqs_33_to_43():
    # For any r = ΔR̃_1 p_12^1 and ξ: Δx̃_1t from (42), Δx̃_2t = Δx̃_1t + r (34), ξ_1 = ξ_2 (35)
    # make the force block (37) of (33) vanish and leave its moment block (38) equal to
    # Γ r + Ψ ξ, (43) — checked on (33) itself, J_oiᵀ S_i Δx̃_i with the sticks p_1r − p_2r = d.
    rng = np.random.default_rng(3)
    for _ in range(5):
        S1, S2 = _random_spd(rng), _random_spd(rng)
        R, p = _rotation(rng), rng.normal(size=3)
        gamma, psi = C.lemma3_gamma_psi(S1, S2, R, p)
        r, xi = rng.normal(size=3), rng.normal(size=3)
        S1t, S1c, _ = C.stiffness_blocks(S1)
        S2t, S2c, _ = C.stiffness_blocks(S2)
        t1 = -np.linalg.solve(S1t + S2t, S2t @ r + (S1c + S2c) @ xi)
        t2 = t1 + r
        p1 = rng.normal(size=3)
        p2 = p1 - R @ p
        total = (object_jacobian(p1).T @ S1 @ np.concatenate((t1, xi))
                 + object_jacobian(p2).T @ S2 @ np.concatenate((t2, xi)))
        np.testing.assert_allclose(total[:3], 0.0, atol=1e-9)
        np.testing.assert_allclose(total[3:], gamma @ r + psi @ xi, atol=1e-9)


def test_W_rows_and_hadamard_ratio():
    gamma, psi = np.diag([1.0, 2.0, 3.0]), np.eye(3)
    R_1r = np.eye(3)
    R_1d = C._rotation([0.0, 0.0, 1.0], 0.1)  # the n and s columns change, a does not
    p = np.array([1.0, 0.0, 0.0])
    W = C.lemma3_W(gamma, psi, R_1d, R_1r, p)
    delta = R_1d - R_1r
    np.testing.assert_allclose(W[0], delta[:, 0] @ gamma)
    np.testing.assert_allclose(W[1], delta[:, 1] @ gamma)
    np.testing.assert_allclose(W[2], np.cross(R_1d @ p, R_1r @ p))
    assert C.hadamard_ratio(np.diag([2.0, 3.0, 5.0])) == pytest.approx(1.0)
    assert C.hadamard_ratio([[1.0, 0, 0], [2.0, 0, 0], [0, 0, 1.0]]) == 0.0


def test_linearized_grasp_stiffness_and_L_bound():
    S = np.diag([1.0, 2, 3, 4, 5, 6])
    K = C.linearized_grasp_stiffness([S, S], [np.zeros(3), np.zeros(3)])
    np.testing.assert_allclose(K, 2 * S)
    assert C.smallest_eigenvalue(K) == pytest.approx(2.0)
    sigma = C.angle_axis_L_singular_values(math.radians(60.0))
    assert sigma.min() == pytest.approx(0.5) and np.prod(sigma) == pytest.approx(0.375)
    assert C.angle_axis_L_singular_values(math.pi / 2).min() == pytest.approx(0.0, abs=1e-15)


def test_format_table():
    conditions = [C.Condition("a", "Prop. 1", "λ_min = 1", 1.0, True),
                  C.Condition("bb", "Remark 2", "λ_min = -2", -2.0, False, "under-estimated"),
                  C.Condition("c", "Lemma 3", "n/a", math.nan, None, "two arms only")]
    table = C.format_table(conditions)
    lines = table.splitlines()
    assert lines[0].split() == ["condition", "paper", "value", "margin", "result", "note"]
    assert set(lines[1].replace(" ", "")) == {"-"}
    assert "pass" in lines[2] and "FAIL" in lines[3] and "n/a" in lines[4]
    assert lines[3].index("FAIL") == lines[2].index("pass")  # aligned columns
    assert lines[-1] == "1 condition(s) fail"
    assert not C.all_passed(conditions) and C.all_passed([conditions[0], conditions[2]])


def test_the_paper_scenario_passes_every_condition(tmp_path, capsys):
    path = tmp_path / "paper.yaml"
    path.write_text(scenario_yaml(Scenario()))
    assert main(["check", str(path), "--samples", "2"]) == 0
    out = capsys.readouterr().out
    assert "FAIL" not in out and out.rstrip().endswith("every condition holds")
    for needle in ("Prop. 1", "Prop. 2", "Remark 2", "Lemma 3, (44)", "Lemma 3, (48)",
                   "held at t = 0.167 s", "end of motion"):
        assert needle in out


def test_a_surface_stiffer_than_the_model_fails_remark_2(tmp_path, capsys):
    scenario = Scenario()
    scenario.plant.environment.stiffness = 2.0e4  # the model keeps 1e4 N/m: under-estimated
    path = tmp_path / "stiff_surface.yaml"
    path.write_text(scenario_yaml(scenario))
    assert main(["check", str(path), "--samples", "0"]) == 1
    out = capsys.readouterr().out
    failing = [line for line in out.splitlines() if "FAIL" in line]
    assert len(failing) == 1 and "Remark 2" in failing[0] and "under-estimated" in failing[0]
    assert "-9901" in failing[0]  # 98.7 + (1e4 − 2e4)


def test_bad_input_exits_2(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(scenario_yaml(Scenario()).replace("rotation_deg: 20.0", "rotation_deg: 95.0"))
    assert main(["check", str(path)]) == 2
    assert main(["check", "--samples", "-1"]) == 2


def test_a_stiff_three_arm_grasp_is_unstable_along_the_path():
    # Stable at the start (ρ 0.991), unstable late in the motion and at its end with the
    # tuning of the start (ρ 1.08 at t = 0.4 s, 1.13 at 0.5 s). On the minimum-jerk profile,
    # whose pose at 0.4 s has made 94 % of the turn (the paper's touchdown profile, v̂ = 1, only
    # 78 % there: ρ 0.991, stable; its end is the same pose).
    scenario = three_arm_scenario()
    scenario.task.touchdown_speed = 0.0
    scenario.plant.grasp.translational_stiffness = 1e6
    scenario.plant.grasp.rotational_stiffness = 1e4
    conditions = {c.name: c for c in C.check_scenario(scenario, samples=4)}
    assert conditions["sampled loop stable at the start"].passed
    assert conditions["sampled loop stable held at t = 0.1 s"].passed
    assert not conditions["sampled loop stable held at t = 0.4 s"].passed
    assert not conditions["sampled loop stable held at the end of motion (t = 0.5 s)"].passed
    assert conditions["Γ, Ψ full rank, det W ≠ 0"].passed is None  # two arms only
    assert conditions["Σ J_oiᵀ S_i J_oi regular"].passed
    failed = [c.name for c in conditions.values() if c.passed is False]
    assert len(failed) == 2
