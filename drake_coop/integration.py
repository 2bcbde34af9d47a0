"""How the stiff grasp is integrated: the simulator configuration, chosen from the plant's modes.

The tight grasp makes the plant stiff: each hand holds the ball through a 6-axis F/T sensor of
1e5–1e7 N/m, and the ball (0.1 kg, 4e-4 kg m²) rings against them at 10³–10⁴ rad/s. The controllers
run at 1 kHz as discrete systems, so the integrator must stop at every tick anyway and can never
take steps longer than the control period. Two schemes were measured on the holding cell
(``benchmarks/plant_benchmark.py``; numbers in the README):

* ``implicit_euler`` (error-controlled, steps ≤ the period) is stable for any stiffness, but on a
  cell at or near rest Drake's Newton iteration sees updates at round-off level, takes their ratio
  for divergence, and re-forms its finite-difference Jacobian (one derivative evaluation per state)
  at about every other step: about 0.4 × real time at 1e6 N/m;
* ``semi_explicit_euler`` (symplectic Euler, fixed step) needs one derivative evaluation per step
  and is stable while h |λ| < 2 for the plant's fastest mode λ. With h |λ| ≤ 1 it is several times
  faster at 1e5–1e6 N/m, and with no numerical damping it does not add to the paper's tiny
  environment damping (b = 1 N s/m).

:func:`plant_eigenvalues` linearizes the plant's continuous dynamics (finite differences of Drake's
own time derivatives, at a given context, inputs held) and :func:`grasp_simulator_config` picks the
fixed step from the fastest eigenvalue, or checks a step the user gave.
"""

import math

import numpy as np
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import Context, Diagram

#: Fixed-step explicit schemes and the largest h |λ| each is stable for (real or imaginary λ).
EXPLICIT_STABILITY_LIMIT = {"semi_explicit_euler": 2.0, "runge_kutta2": 2.0, "runge_kutta3": 1.7}
#: The step keeps h |λ_max| at most this (half the semi-explicit Euler limit).
STEP_SAFETY = 1.0


def plant_eigenvalues(diagram: Diagram, context: Context | None = None) -> np.ndarray:
    """Eigenvalues of the linearized continuous dynamics of ``diagram`` at ``context``.

    Every input is held at its value in ``context`` (discrete controller outputs are held
    between ticks, so this is the plant's open-loop linearization between ticks). Forward
    differences of ``EvalTimeDerivatives`` with a relative step of 1e-7.
    """
    context = context.Clone() if context is not None else diagram.CreateDefaultContext()
    x0 = context.get_continuous_state_vector().CopyToVector()
    f0 = diagram.EvalTimeDerivatives(context).CopyToVector()
    jacobian = np.empty((x0.size, x0.size))
    for j in range(x0.size):
        x = x0.copy()
        step = 1e-7 * max(1.0, abs(x0[j]))
        x[j] += step
        context.SetContinuousState(x)
        jacobian[:, j] = (diagram.EvalTimeDerivatives(context).CopyToVector() - f0) / step
    return np.linalg.eigvals(jacobian)


def grasp_simulator_config(
    diagram: Diagram,
    control_period: float = 1e-3,
    integration_scheme: str = "semi_explicit_euler",
    context: Context | None = None,
) -> SimulatorConfig:
    """The simulator configuration for the cell in ``diagram``, run with ``control_period``.

    For an explicit scheme the fixed step is the largest divisor h = period / m with
    h |λ_max| <= STEP_SAFETY; for ``implicit_euler`` and other error-controlled schemes it is
    error control at accuracy 1e-3 with steps <= the period.
    """
    if integration_scheme in EXPLICIT_STABILITY_LIMIT:
        fastest = float(np.max(np.abs(plant_eigenvalues(diagram, context))))
        substeps = max(1, math.ceil(control_period * fastest / STEP_SAFETY))
        return SimulatorConfig(
            integration_scheme=integration_scheme, max_step_size=control_period / substeps,
            use_error_control=False, target_realtime_rate=0.0, publish_every_time_step=False,
        )
    return SimulatorConfig(
        integration_scheme=integration_scheme, accuracy=1e-3, max_step_size=control_period,
        use_error_control=True, target_realtime_rate=0.0, publish_every_time_step=False,
    )


def check_simulator_config(
    config: SimulatorConfig, diagram: Diagram, context: Context | None = None,
    field: str = "simulator",
) -> None:
    """Raise ``ValueError`` naming ``field`` if a fixed explicit step would be unstable."""
    limit = EXPLICIT_STABILITY_LIMIT.get(config.integration_scheme)
    if limit is None:
        return
    if config.use_error_control:
        return  # error control shrinks the step as needed (slowly, but stably)
    fastest = float(np.max(np.abs(plant_eigenvalues(diagram, context))))
    if config.max_step_size * fastest >= limit:
        raise ValueError(
            f"{field}.max_step_size = {config.max_step_size:g} s: {config.integration_scheme} "
            f"is unstable on this plant, whose fastest mode has |λ| = {fastest:.4g} 1/s; "
            f"allowed < {limit / fastest:.3g} s (h |λ| < {limit})"
        )
