"""``drake-coop check``: the paper's stability conditions for a scenario, checked and shown.

:func:`check_scenario` builds the scenario's diagram (as a run does: validated, every arm's reach
along the commanded path checked) and evaluates, for its controller,

1. **Proposition 1**: K_p, K_v positive definite (smallest eigenvalue); D_i, S_i, B_i of the
   internal impedance as tuned at the start, eqs. (22)–(24), positive definite; and the
   orientation errors "sufficiently small": L of eq. (9) has singular values cos θ, cos(θ/2),
   cos(θ/2) (:mod:`drake_coop.math.so3`), so it is singular at θ = 90°; the stages stop at
   θ = 60° (:data:`drake_coop.math.impedance.MAX_ORIENTATION_ERROR_DEG`), where σ_min(L) = 1/2,
   cond(L) = √3 and det L = 3/8 — L⁻¹ amplifies the commanded angular acceleration at most
   twofold. The task's whole rotation is compared with that guard (the error a follower that
   stood still while its leader made the whole turn would see).
2. **Proposition 2**: D_o, B_o − ΣB_env, S_o − ΣS_env positive definite (the config's
   ``external_impedance`` inertia, damping, stiffness are exactly these), and **Remark 2**: the
   same matrices with the *real* surface (``plant.environment``) in place of the model
   (``controller.environment_model``): S_o − ΣS_env,real = (S_o − ΣS_env) + (S_env − S_env,real)Σ.
3. **Lemma 3**, eqs. (33)–(48), for two arms: Γ (44), Ψ (45) full rank and det W ≠ 0 (48) with
   S_i of the start's tuning (fixed in world during the task) at the start and at sampled poses
   of the commanded path; and, for any number of arms, its linearization: with the tight grasp
   (34)–(35) every Δx̃_i = J_oi ε for one object error ε, so (32) is K ε = 0 with
   K = Σ J_oiᵀ S_i J_oi, which must be regular (:func:`linearized_grasp_stiffness`).
4. **The sampled-data loop**: the one-tick spectral radius ρ
   (:mod:`drake_coop.stability.multipliers`) at the start, held at ``samples`` poses along the
   commanded path with the run's own tuning, and held at the end of the motion (on the surface;
   pressing the commanded contact force for a controller that presses it,
   :func:`drake_coop.stability.holds.end_of_motion_hold`), each hold with the squeeze commanded
   then in the sensors (:func:`drake_coop.stability.holds.held_radius`), as a run does before
   simulating at its ``simulation.path_checks`` poses. Each costs ~0.15 s.

What applies to a controller is what its registry entry gives
(:class:`drake_coop.diagrams.controllers.Controller`): ``motion_gains``, ``tuning``,
``external_impedance`` and ``asymptotically_stable``; conditions that do not apply to the
scenario's controller are listed as ``n/a``.
"""

import dataclasses as dc
import itertools
import math

import numpy as np

from drake_coop.config.controllers import controller_name
from drake_coop.config.scenario import (
    MAX_PATH_CHECKS,
    Scenario,
    motion_window,
    validate_scenario,
)
from drake_coop.diagrams.controllers import lookup
from drake_coop.diagrams.scenario_diagram import ScenarioDiagram, build_diagram
from drake_coop.errors import ConfigError
from drake_coop.math.cooperative_kinematics import object_jacobian
from drake_coop.math.impedance import MAX_ORIENTATION_ERROR_DEG
from drake_coop.math.so3 import skew
from drake_coop.math.spatial import ANGULAR, LINEAR
from drake_coop.stability.holds import (
    acceptable_radius,
    commanded_pose,
    deterministic,
    end_of_motion_hold,
    held_radius,
    path_check_times,
    rest_radius,
)

#: The default number of poses along the commanded path where the sampled loop is checked.
DEFAULT_SAMPLES = 4
#: The most poses along the path ``check`` holds the loop at (as ``simulation.path_checks``).
MAX_SAMPLES = MAX_PATH_CHECKS
#: Test angle (deg) of the orientation errors at which W of eq. (48) is evaluated.
W_TEST_ANGLE_DEG = 5.0


@dc.dataclass
class Condition:
    """One checked condition: ``passed`` is None when it does not apply to the controller."""

    name: str
    reference: str     #: where in the paper
    value: str         #: what was computed, in words and numbers
    margin: float      #: how far from failing (> 0 holds); NaN when not applicable
    passed: bool | None
    note: str = ""


# ---------------------------------------------------------------------------------------------
# The pure math


def smallest_eigenvalue(matrix) -> float:
    """λ_min of the symmetric part of ``matrix`` (positive definite iff > 0)."""
    matrix = np.asarray(matrix, dtype=float)
    return float(np.linalg.eigvalsh(0.5 * (matrix + matrix.T)).min())


def angle_axis_L_singular_values(angle_rad: float) -> np.ndarray:
    """The singular values of L of eq. (9) at an orientation error θ: cos θ, cos(θ/2) twice."""
    return np.array([math.cos(angle_rad), math.cos(angle_rad / 2), math.cos(angle_rad / 2)])


def stiffness_blocks(S):
    """(S_t, S_c, S_α) of S = [[S_t, S_c], [S_cᵀ, S_α]] (paper order [translation; rotation])."""
    S = np.asarray(S, dtype=float)
    return S[LINEAR, LINEAR], S[LINEAR, ANGULAR], S[ANGULAR, ANGULAR]


def lemma3_gamma_psi(S1, S2, R_1r, p12_1) -> tuple[np.ndarray, np.ndarray]:
    """Γ of eq. (44) and Ψ of eq. (45) for the stiffnesses S_1, S_2, the reference orientation
    R_1r of end-effector 1 and p_12^1 (the vector from T_1 to T_2 in T_1).

    With A = S_1cᵀ − Λ(R_1r p_12^1) S_1t − S_2cᵀ S_2t⁻¹ S_1t (the factor of Δx̃_1t in (41)):
    Γ = −A (S_1t + S_2t)⁻¹ S_2t and
    Ψ = S_1α + S_2α − S_2cᵀ S_2t⁻¹ (S_1c + S_2c) − Λ(R_1r p_12^1) S_1c
        − A (S_1t + S_2t)⁻¹ (S_1c + S_2c).
    (Derived again from (37)–(42); the printed (41) misplaces a parenthesis, (44)–(45) agree.)
    """
    S1t, S1c, S1a = stiffness_blocks(S1)
    S2t, S2c, S2a = stiffness_blocks(S2)
    lam = skew(np.asarray(R_1r, dtype=float) @ np.asarray(p12_1, dtype=float))
    S2t_inv = np.linalg.inv(S2t)
    A = S1c.T - lam @ S1t - S2c.T @ S2t_inv @ S1t
    sum_t_inv = np.linalg.inv(S1t + S2t)
    gamma = -A @ sum_t_inv @ S2t
    psi = (S1a + S2a - S2c.T @ S2t_inv @ (S1c + S2c) - lam @ S1c
           - A @ sum_t_inv @ (S1c + S2c))
    return gamma, psi


def lemma3_W(gamma, psi, R_1d, R_1r, p12_1) -> np.ndarray:
    """W of eq. (48) for desired and reference orientations R_1d ≠ R_1r of end-effector 1.

    Rows: two columns of ΔR̃_1 = R_1d − R_1r times Ψ⁻¹Γ (the paper takes n and s; here the two
    columns whose cross product is largest, the two independent ones whatever the error's axis),
    and (Λ(R_1d p_12^1) R_1r p_12^1)ᵀ of eq. (47).
    """
    R_1d, R_1r = np.asarray(R_1d, dtype=float), np.asarray(R_1r, dtype=float)
    p = np.asarray(p12_1, dtype=float)
    delta = R_1d - R_1r
    a, b = max(itertools.combinations(range(3), 2),
               key=lambda pair: np.linalg.norm(np.cross(delta[:, pair[0]], delta[:, pair[1]])))
    M = np.linalg.solve(psi, gamma)
    return np.vstack((delta[:, a] @ M, delta[:, b] @ M, np.cross(R_1d @ p, R_1r @ p)))


def hadamard_ratio(matrix) -> float:
    """|det M| / Π ‖row_j‖, in [0, 1]: 0 for a singular M, 1 for orthogonal rows (a
    dimensionless measure of how far W's rows are from linearly dependent)."""
    matrix = np.asarray(matrix, dtype=float)
    norms = np.prod(np.linalg.norm(matrix, axis=1))
    return float(abs(np.linalg.det(matrix)) / norms) if norms > 0 else 0.0


def error_axes(count: int = 26) -> np.ndarray:
    """Unit axes: the 26 directions to a cube's faces, edges and corners (first ``count``)."""
    axes = [np.array(v, dtype=float) for v in itertools.product((-1, 0, 1), repeat=3) if any(v)]
    return np.array([v / np.linalg.norm(v) for v in axes])[:count]


def lemma3_margins(S1, S2, R_1r, p12_1, angle_deg: float = W_TEST_ANGLE_DEG) -> dict:
    """Lemma 3's numbers at one pose: σ_min of Γ and Ψ (and their ranks), and the smallest
    Hadamard ratio of W over orientation errors R_1d = Rot(k, θ) R_1r, θ = ``angle_deg``, about
    the :func:`error_axes` k not parallel to R_1r p_12^1 (about that axis ΔR̃_1 p_12^1 = 0 holds by
    itself). Also det W at that worst axis."""
    gamma, psi = lemma3_gamma_psi(S1, S2, R_1r, p12_1)
    d = np.asarray(R_1r, dtype=float) @ np.asarray(p12_1, dtype=float)
    worst, worst_det = math.inf, math.nan
    for k in error_axes():
        if np.linalg.norm(np.cross(k, d)) < 1e-9 * np.linalg.norm(d):
            continue
        R_1d = _rotation(k, math.radians(angle_deg)) @ np.asarray(R_1r, dtype=float)
        W = lemma3_W(gamma, psi, R_1d, R_1r, p12_1)
        ratio = hadamard_ratio(W)
        if ratio < worst:
            worst, worst_det = ratio, float(np.linalg.det(W))
    s_gamma = np.linalg.svd(gamma, compute_uv=False)
    s_psi = np.linalg.svd(psi, compute_uv=False)
    return {"gamma_rank": int(np.linalg.matrix_rank(gamma)), "gamma_sigma_min": float(s_gamma[-1]),
            "gamma_cond": _condition(s_gamma),
            "psi_rank": int(np.linalg.matrix_rank(psi)), "psi_sigma_min": float(s_psi[-1]),
            "psi_cond": _condition(s_psi),
            "W_hadamard_min": worst, "W_det": worst_det}


def _condition(singular_values) -> float:
    return float(singular_values[0] / singular_values[-1]) if singular_values[-1] > 0 else math.inf


def linearized_grasp_stiffness(stiffnesses, sticks) -> np.ndarray:
    """K = Σ J_oiᵀ S_i J_oi: (32) linearized under the tight grasp, Δx̃_i = J_oi(p_i) ε.

    Regular (indeed positive definite) for positive definite S_i, since J_oi is regular; its
    smallest eigenvalue is the margin of the equilibrium's uniqueness for any number of arms.
    """
    return sum(object_jacobian(p).T @ np.asarray(S, dtype=float) @ object_jacobian(p)
               for S, p in zip(stiffnesses, sticks, strict=True))


def _rotation(axis, angle: float) -> np.ndarray:
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = skew(k)
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


# ---------------------------------------------------------------------------------------------
# The scenario's conditions


def _na(name: str, reference: str, why: str) -> Condition:
    return Condition(name, reference, "n/a", math.nan, None, why)


def _pd(name: str, reference: str, matrices, note: str = "") -> Condition:
    """Positive definiteness of every matrix in ``matrices`` (smallest eigenvalue as margin)."""
    margin = min(smallest_eigenvalue(m) for m in matrices)
    return Condition(name, reference, f"λ_min = {margin:.4g}", margin, margin > 0, note)


def check_scenario(scenario: Scenario, samples: int = DEFAULT_SAMPLES) -> list[Condition]:
    """Every condition of the paper that applies to ``scenario``'s controller (module docstring).

    Raises :class:`~drake_coop.errors.ConfigError` on bad input (as a run would, before it
    simulates: a grasp out of reach along the path, ...).
    """
    if not (isinstance(samples, int) and not isinstance(samples, bool)
            and 0 <= samples <= MAX_SAMPLES):
        raise ConfigError(f"samples (--samples) = {samples}: must be an integer within [0, "
                          f"{MAX_SAMPLES}] "
                          f"(poses along the commanded path, ~0.3 s each)")
    validate_scenario(scenario)
    checked = deterministic(scenario)
    built = build_diagram(checked)
    config = scenario.controller
    name = controller_name(config)
    conditions = []
    conditions += _proposition1(scenario, built)
    conditions += _proposition2(scenario)
    conditions += _lemma3(scenario, built, samples)
    conditions += _sampled_loop(built, samples)
    for condition in conditions:
        if condition.passed is None and not condition.note:
            condition.note = f"not part of {name}"
    return conditions


def _tuning(built: ScenarioDiagram):
    """Each arm's (D_i, S_i, B_i) as tuned at the start, for a controller whose registry entry
    gives them (``tuning``); None otherwise."""
    hook = built.entry.tuning
    return None if hook is None else hook(built.controller)


def _proposition1(scenario: Scenario, built: ScenarioDiagram) -> list[Condition]:
    config = scenario.controller
    name = controller_name(config)
    rows = []
    controller = lookup(config)
    if controller.motion_gains is not None:
        kp, kv = controller.motion_gains(config)
        rows.append(_pd("K_p positive definite", "Prop. 1, (7)", [np.diag(kp)]))
        rows.append(_pd("K_v positive definite", "Prop. 1, (7)", [np.diag(kv)]))
    else:
        rows.append(_na("K_p, K_v positive definite", "Prop. 1, (7)",
                        f"{name} has no motion controller (7)"))
    tuning = _tuning(built)
    if tuning:
        for label, index in (("D_i", 0), ("S_i", 1), ("B_i", 2)):
            rows.append(_pd(f"{label} positive definite (every arm)", "Prop. 1, (22)-(24)",
                            [t[index] for t in tuning], "as tuned at the start"))
    else:
        rows.append(_na("D_i, S_i, B_i positive definite", "Prop. 1, (12)",
                        f"{name} has no internal impedance (12)"))
    guard = math.radians(MAX_ORIENTATION_ERROR_DEG)
    sigma = angle_axis_L_singular_values(guard)
    rows.append(Condition(
        "L regular within the stages' guard", "Prop. 1, (9)",
        f"guard {MAX_ORIENTATION_ERROR_DEG:g}°: σ_min(L) = {sigma.min():.3f}, cond(L) = "
        f"{sigma.max() / sigma.min():.3f}, det L = {np.prod(sigma):.3f}",
        90.0 - MAX_ORIENTATION_ERROR_DEG, MAX_ORIENTATION_ERROR_DEG < 90.0,
        "L singular at 90° (σ = cos θ, cos θ/2, cos θ/2); margin in deg"))
    turn = max((abs(segment.turn.deg) for segment in scenario.task.segments
                if segment.turn is not None), default=0.0) if scenario.task.segments \
        else abs(scenario.task.rotation_deg)
    rows.append(Condition(
        "task rotation within the guard", "Prop. 1, (12), (16)",
        f"{turn:g}° (σ_min(L) = {math.cos(math.radians(turn)):.3f} there)",
        MAX_ORIENTATION_ERROR_DEG - turn, turn < MAX_ORIENTATION_ERROR_DEG,
        "the error a follower left at rest would see; margin in deg"))
    return rows


def _proposition2(scenario: Scenario) -> list[Condition]:
    config = scenario.controller
    hook = lookup(config).external_impedance
    if hook is None:
        return [_na("D_o, B_o − ΣB_env, S_o − ΣS_env positive definite", "Prop. 2, (21)",
                    f"{controller_name(config)} has no external impedance (16)")]
    external, model = hook(config)
    real = scenario.plant.environment
    normal = np.array([0.0, 0.0, 1.0])  # the surface is horizontal (plant.environment)
    selection = np.zeros((6, 6))
    selection[LINEAR, LINEAR] = np.outer(normal, normal)
    rows = [_pd("D_o positive definite", "Prop. 2, (16)", [np.diag(external.inertia)]),
            _pd("B_o − ΣB_env positive definite", "Prop. 2, (21)", [np.diag(external.damping)]),
            _pd("S_o − ΣS_env positive definite", "Prop. 2, (21)",
                [np.diag(external.stiffness)])]
    for label, key, gains in (("S", "stiffness", external.stiffness),
                              ("B", "damping", external.damping)):
        assumed, actual = getattr(model, key), getattr(real, key)
        matrix = np.diag(gains) + (assumed - actual) * selection
        margin = smallest_eigenvalue(matrix)
        verdict = ("over-estimated" if assumed > actual else
                   "under-estimated" if assumed < actual else "exact")
        rows.append(Condition(
            f"{label}_o − Σ{label}_env,real positive definite", "Remark 2",
            f"λ_min = {margin:.4g} (model {assumed:g}, surface {actual:g})", margin,
            margin > 0, f"the surface's {key} is {verdict} by the model"))
    return rows


def _lemma3(scenario: Scenario, built: ScenarioDiagram, samples: int) -> list[Condition]:
    config = scenario.controller
    tuning = _tuning(built)
    if not tuning:
        return [_na("Γ, Ψ full rank, det W ≠ 0", "Lemma 3, (44)-(48)",
                    f"{controller_name(config)} has no internal impedance (12)")]
    stiffnesses = [t[1] for t in tuning]
    arms = built.cell.model.arms
    start, end = motion_window(scenario)
    times = [start, *path_check_times(scenario, samples), end]
    poses = [commanded_pose(built, t) for t in times]
    where = f"start, {samples} poses along the path, end of motion"
    rows = []
    if len(arms) == 2:
        found = []
        for X_WO in poses:
            X_WE1, X_WE2 = (X_WO @ arm.X_OG for arm in arms)
            R_1r = X_WE1.rotation().matrix()
            p12_1 = R_1r.T @ (X_WE2.translation() - X_WE1.translation())
            found.append(lemma3_margins(stiffnesses[0], stiffnesses[1], R_1r, p12_1))
        worst_gamma = min(found, key=lambda f: f["gamma_sigma_min"])
        worst_psi = min(found, key=lambda f: f["psi_sigma_min"])
        worst_w = min(found, key=lambda f: f["W_hadamard_min"])
        rows.append(Condition(
            "Γ full rank", "Lemma 3, (44)",
            f"rank {min(f['gamma_rank'] for f in found)}, σ_min = "
            f"{worst_gamma['gamma_sigma_min']:.4g}, cond {worst_gamma['gamma_cond']:.3g}",
            worst_gamma["gamma_sigma_min"], all(f["gamma_rank"] == 3 for f in found),
            f"worst of {where}"))
        rows.append(Condition(
            "Ψ full rank", "Lemma 3, (45)",
            f"rank {min(f['psi_rank'] for f in found)}, σ_min = {worst_psi['psi_sigma_min']:.4g}"
            f", cond {worst_psi['psi_cond']:.3g}",
            worst_psi["psi_sigma_min"], all(f["psi_rank"] == 3 for f in found),
            f"worst of {where}"))
        rows.append(Condition(
            "det W ≠ 0", "Lemma 3, (48)",
            f"det W = {worst_w['W_det']:.3g}, |det W| / Π‖w_j‖ = {worst_w['W_hadamard_min']:.3g}",
            worst_w["W_hadamard_min"], worst_w["W_hadamard_min"] > 1e-9,
            f"worst over 26 error axes at {W_TEST_ANGLE_DEG:g}°, {where}"))
    else:
        rows.append(_na("Γ, Ψ full rank, det W ≠ 0", "Lemma 3, (44)-(48)",
                        f"the paper derives (37)-(48) for two arms; {len(arms)} here"))
    margins = []
    for X_WO in poses:
        sticks = [X_WO.translation() - (X_WO @ arm.X_OG).translation() for arm in arms]
        margins.append(smallest_eigenvalue(linearized_grasp_stiffness(stiffnesses, sticks)))
    margin = min(margins)
    rows.append(Condition(
        "Σ J_oiᵀ S_i J_oi regular", "Lemma 3, (32)-(36) linearized",
        f"λ_min = {margin:.4g}", margin, margin > 0, f"{len(arms)} arms, worst of {where}"))
    return rows


def _sampled_loop(built: ScenarioDiagram, samples: int) -> list[Condition]:
    scenario = built.scenario
    controller = built.entry
    bound = 1.0 if controller.asymptotically_stable else 1.001
    rows = []

    def row(label: str, radius: float, note: str) -> Condition:
        return Condition(f"sampled loop stable {label}", "one-tick ρ (multipliers.py)",
                         f"ρ = {radius:.4f}", bound - radius, acceptable_radius(radius, controller),
                         note)

    start = rest_radius(built)
    rows.append(row("at the start", start, "the run refuses ρ ≥ 1 here"))
    for t in path_check_times(scenario, samples):
        rows.append(row(f"held at t = {t:.3g} s", held_radius(built, commanded_pose(built, t), t),
                        "tuning of the start, the squeeze of t in the sensors"))
    end = motion_window(scenario)[1]
    time, depth = end_of_motion_hold(built)
    rows.append(row(f"held at the end of motion (t = {end:g} s)",
                    held_radius(built, commanded_pose(built, end), time, depth=depth),
                    (f"pressing the contact force commanded at {time:g} s; "
                     if depth is not None else "") + "the run refuses ρ ≥ 1 here"))
    return rows


def all_passed(conditions: list[Condition]) -> bool:
    """True when every condition that applies holds."""
    return all(condition.passed is not False for condition in conditions)


def format_table(conditions: list[Condition]) -> str:
    """The conditions as a plain-text table: condition, reference, value, margin, result, note."""
    header = ("condition", "paper", "value", "margin", "result", "note")
    rows = [(c.name, c.reference, c.value, "" if math.isnan(c.margin) else f"{c.margin:.4g}",
             "n/a" if c.passed is None else "pass" if c.passed else "FAIL", c.note)
            for c in conditions]
    widths = [max(len(r[j]) for r in (header, *rows)) for j in range(len(header))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip()
             for r in (header, tuple("-" * w for w in widths), *rows)]
    failed = sum(c.passed is False for c in conditions)
    lines.append("")
    lines.append("every condition holds" if failed == 0 else
                 f"{failed} condition(s) fail")
    return "\n".join(lines)
