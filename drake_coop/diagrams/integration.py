"""How the stiff grasp is integrated: the simulator configuration, chosen from the plant's modes.

The tight grasp makes the plant stiff: each hand holds the ball through a 6-axis F/T sensor of
1e5–1e7 N/m, and the ball (0.1 kg, 4e-4 kg m²) rings against them at 10³–10⁴ rad/s. The controllers
run at 1 kHz as discrete systems, so the integrator must stop at every tick anyway and can never
take steps longer than the control period. Two schemes were measured on the holding cell
(``benchmarks/plant_benchmark.py``; numbers in docs/benchmarks.md):

* ``implicit_euler`` (error-controlled, steps ≤ the period) is stable for any stiffness, but on a
  cell at or near rest Drake's Newton iteration sees updates at round-off level, takes their ratio
  for divergence, and re-forms its finite-difference Jacobian (one derivative evaluation per state)
  at about every other step: about 0.4 × real time at 1e6 N/m;
* ``semi_explicit_euler`` (symplectic Euler, fixed step) needs one derivative evaluation per step
  and has no numerical damping to add to the paper's tiny environment damping (b = 1 N s/m). On a
  mode ẍ + 2ζω ẋ + ω² x = 0 its step matrix has determinant 1 − 2ζωh and trace
  2 − 2ζωh − ω²h², so it is stable exactly while ωh < 2(√(1 + ζ²) − ζ): h |λ| < 2 undamped, but
  only < 1.24 at ζ = 0.5 (a real, overdamped λ: h |λ| < 1). The damped sensor modes are such
  modes: a step that kept only h |λ| ≤ 1 diverged at ζ = 0.3–0.35
  (``drake_coop.stability.multipliers`` found one-tick multipliers of 2.3 and 31 that halving the
  step removed).

:func:`plant_eigenvalues` linearizes the plant's continuous dynamics (finite differences of Drake's
own time derivatives, at a given context, inputs held); :func:`stable_step` is the largest step
within that bound for every mode, times STEP_SAFETY (the modes move as the arms do);
:func:`grasp_simulator_config` picks the fixed step, :func:`check_simulator_config` checks a step
the user gave.
"""

import math

import numpy as np
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import Context, Diagram

from drake_coop.config.scenario import MIN_STEP_S
from drake_coop.errors import ConfigError

#: The fixed-step explicit schemes supported for the grasp.
EXPLICIT_SCHEMES = ("semi_explicit_euler", "runge_kutta3")
#: Fraction of the stability bound the chosen step uses.
STEP_SAFETY = 0.7


def stability_bound(eigenvalue: complex, scheme: str = "semi_explicit_euler") -> float:
    """The largest stable h |λ| for a mode ``eigenvalue`` λ of the linearized plant.

    Semi-explicit Euler: 2(√(1 + ζ²) − ζ) for a complex λ with damping ratio ζ = −Re λ / |λ|,
    1 for a real λ. Runge–Kutta 3: √3 on the imaginary axis, 2.5 on the real one; 1.7 is taken.
    """
    if scheme == "runge_kutta3":
        return 1.7
    magnitude = abs(eigenvalue)
    if magnitude == 0.0:
        return np.inf
    if abs(eigenvalue.imag) < 1e-9 * magnitude:
        return 1.0
    zeta = max(0.0, -eigenvalue.real / magnitude)
    return 2.0 * (np.sqrt(1.0 + zeta * zeta) - zeta)


def stable_step(eigenvalues: np.ndarray, scheme: str = "semi_explicit_euler") -> float:
    """min over modes of stability_bound(λ) / |λ| (s): the largest stable fixed step."""
    bounds = [stability_bound(complex(value), scheme) / abs(value)
              for value in eigenvalues if abs(value) > 0.0]
    return float(min(bounds)) if bounds else np.inf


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
    if not np.all(np.isfinite(jacobian)):
        raise ConfigError("the plant's dynamics are not finite at the start (a stiffness, damping "
                          "or mass under plant. so large or so small that they overflow)")
    return np.linalg.eigvals(jacobian)


def grasp_simulator_config(
    diagram: Diagram,
    control_period: float = 1e-3,
    integration_scheme: str = "semi_explicit_euler",
    context: Context | None = None,
) -> SimulatorConfig:
    """The simulator configuration for the cell in ``diagram``, run with ``control_period``.

    For an explicit scheme the fixed step is the largest divisor h = period / m with
    h <= STEP_SAFETY · :func:`stable_step`; for ``implicit_euler`` and other error-controlled
    schemes it is error control at accuracy 1e-3 with steps <= the period.
    """
    if integration_scheme in EXPLICIT_SCHEMES:
        limit = STEP_SAFETY * stable_step(plant_eigenvalues(diagram, context), integration_scheme)
        if limit < MIN_STEP_S:
            raise ConfigError(
                f"the plant's fastest mode needs integration steps of {limit:.3g} s, below "
                f"{MIN_STEP_S:g} s: too stiff, too damped or too light to simulate (the grasp's "
                f"plant.grasp.translational_stiffness, .rotational_stiffness and .damping_ratio, "
                f"plant.ball.mass and, in contact, plant.environment.stiffness and .damping set "
                f"it)")
        substeps = max(1, math.ceil(control_period / limit))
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
    if config.integration_scheme not in EXPLICIT_SCHEMES or config.use_error_control:
        return  # implicit, or error control shrinks the step as needed (slowly, but stably)
    limit = stable_step(plant_eigenvalues(diagram, context), config.integration_scheme)
    if config.max_step_size >= limit:
        raise ValueError(
            f"{field}.max_step_size = {config.max_step_size:g} s: {config.integration_scheme} "
            f"is unstable on this plant's fastest-damped modes; allowed < {limit:.3g} s"
        )


def resolve_simulator_config(diagram: Diagram, control_period: float,
                             requested: SimulatorConfig,
                             field: str = "simulation.simulator",
                             context: Context | None = None) -> SimulatorConfig:
    """The simulator configuration a run uses, from the scenario's ``requested`` one.

    ``max_step_size == 0`` means derived from the plant's modes (:func:`grasp_simulator_config`,
    linearized at ``context`` (default: the diagram's default context), with
    ``requested.accuracy`` for error-controlled schemes); a nonzero step is used as given,
    and a fixed explicit step that is unstable on the plant is refused (ConfigError naming
    ``field``).
    """
    if requested.max_step_size == 0.0:
        config = grasp_simulator_config(diagram, control_period, requested.integration_scheme,
                                        context)
        if config.use_error_control:
            config.accuracy = requested.accuracy
    else:
        config = SimulatorConfig(
            integration_scheme=requested.integration_scheme,
            max_step_size=requested.max_step_size, accuracy=requested.accuracy,
            use_error_control=requested.use_error_control)
        try:
            check_simulator_config(config, diagram, context, field=field)
        except ValueError as error:
            raise ConfigError(str(error)) from error
    config.target_realtime_rate = requested.target_realtime_rate
    config.publish_every_time_step = requested.publish_every_time_step
    return config
