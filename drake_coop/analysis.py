"""Stability of the sampled closed loop: the Floquet multipliers of one control period.

The cascade runs at a fixed rate while the plant evolves in continuous time, so the closed loop is
a sampled-data system. At a hold (constant commands) the map that takes the whole diagram state —
the plant's continuous state and every controller's discrete state — from one control tick to the
next has a fixed point; the eigenvalues μ of its Jacobian are the closed-loop multipliers, and
the loop is locally asymptotically stable exactly when every |μ| < 1 (continuous-time
eigenvalues λ relate by μ = exp(λ T)).

:func:`closed_loop_multipliers` computes that Jacobian by finite differences of Drake's own
simulation over one period (one ``Simulator.AdvanceTo`` per state component), so it covers
everything in the diagram: the Python stages, the sensors, the integrator. Redundant coordinates
(the ball's unit quaternion, the rotation matrices in the impedance states) add multipliers of
exactly 1 that carry no dynamics; :func:`spectral_radius` leaves those out.
"""

import dataclasses as dc

import numpy as np
from pydrake.systems.analysis import (
    ApplySimulatorConfig,
    InitializeParams,
    Simulator,
    SimulatorConfig,
)
from pydrake.systems.framework import Context, Diagram

#: Multipliers this close to exactly 1 are taken for redundant coordinates.
REDUNDANT_TOLERANCE = 1e-6


def _state_vector(context: Context) -> np.ndarray:
    parts = [context.get_continuous_state_vector().CopyToVector()]
    discrete = context.get_discrete_state()
    for group in range(discrete.num_groups()):
        parts.append(discrete.get_vector(group).CopyToVector())
    return np.concatenate(parts)


def _set_state_vector(context: Context, x: np.ndarray) -> None:
    n = context.num_continuous_states()
    context.SetContinuousState(x[:n])
    discrete = context.get_mutable_discrete_state()
    offset = n
    for group in range(discrete.num_groups()):
        size = discrete.get_vector(group).size()
        discrete.get_mutable_vector(group).SetFromVector(x[offset:offset + size])
        offset += size


def closed_loop_multipliers(diagram: Diagram, context: Context, period: float,
                            simulator_config: SimulatorConfig,
                            relative_step: float = 1e-7) -> np.ndarray:
    """Eigenvalues of the one-period map of ``diagram`` at ``context`` (a control tick).

    ``context`` must hold the state just before a tick's discrete update (as a Simulator leaves
    it after ``AdvanceTo`` a tick time). Costs one simulated period per state component.
    """
    simulator = Simulator(diagram, diagram.CreateDefaultContext())
    ApplySimulatorConfig(simulator_config, simulator)
    start = context.get_time()
    x0 = _state_vector(context)
    params = InitializeParams(suppress_initialization_events=True)

    def advance(x: np.ndarray) -> np.ndarray:
        sim_context = simulator.get_mutable_context()
        sim_context.SetTimeStateAndParametersFrom(context)
        _set_state_vector(sim_context, x)
        simulator.Initialize(params)
        simulator.AdvanceTo(start + period)
        return _state_vector(simulator.get_context())

    f0 = advance(x0)
    jacobian = np.empty((x0.size, x0.size))
    for j in range(x0.size):
        x = x0.copy()
        step = relative_step * max(1.0, abs(x0[j]))
        x[j] += step
        jacobian[:, j] = (advance(x) - f0) / step
    return np.linalg.eigvals(jacobian)


def spectral_radius(multipliers: np.ndarray) -> float:
    """max |μ| over the multipliers that carry dynamics (not within REDUNDANT_TOLERANCE of 1)."""
    dynamic = multipliers[np.abs(multipliers - 1.0) > REDUNDANT_TOLERANCE]
    return float(np.abs(dynamic).max()) if dynamic.size else 0.0


def initial_spectral_radius(diagram: Diagram, period: float,
                            simulator_config: SimulatorConfig,
                            context: Context | None = None) -> float:
    """The spectral radius of the closed loop at the diagram's initial state (at rest, t = 0), or
    at ``context`` (a state at rest, before the initialization events, which this runs)."""
    simulator = Simulator(diagram) if context is None else Simulator(diagram, context.Clone())
    ApplySimulatorConfig(simulator_config, simulator)
    simulator.Initialize()
    return spectral_radius(
        closed_loop_multipliers(diagram, simulator.get_context(), period, simulator_config))


# ---------------------------------------------------------------------------------------------
# The closed-loop modes against the designed ones


@dc.dataclass(frozen=True)
class DesignedMode:
    """A mode the gains design: natural frequency ω (rad/s) and damping ratio ζ."""

    name: str
    frequency: float
    damping_ratio: float


@dc.dataclass(frozen=True)
class MeasuredMode:
    """The closed loop's mode nearest a designed one: ω and ζ, and the poles they come from."""

    designed: DesignedMode
    frequency: float
    damping_ratio: float
    poles: tuple  #: s (rad/s, complex) of the pole pair

    def relative_errors(self) -> tuple[float, float]:
        return (abs(self.frequency / self.designed.frequency - 1.0),
                abs(self.damping_ratio / self.designed.damping_ratio - 1.0))


def continuous_poles(multipliers: np.ndarray, period: float) -> np.ndarray:
    """s = ln μ / T of the multipliers that carry dynamics (see :func:`spectral_radius`): the
    sampled loop's modes as continuous-time poles (rad/s). Multipliers of 0 (states a tick
    overwrites, e.g. a held torque: no continuous-time counterpart) are left out."""
    dynamic = multipliers[(np.abs(multipliers - 1.0) > REDUNDANT_TOLERANCE)
                          & (np.abs(multipliers) > 1e-12)]
    return np.log(dynamic.astype(complex)) / period


def pole_pairs(poles: np.ndarray) -> list[tuple[float, float, tuple]]:
    """Every second-order mode the poles can form, as (ω, ζ, (s₁, s₂)): each complex pole of
    positive imaginary part with its conjugate (ω = |s|, ζ = −Re s / |s|), and every two real
    poles (ω = √(s₁ s₂), ζ = −(s₁ + s₂) / (2ω)): a critically damped design's double pole is
    split in two real ones by the sampling (the paper's external impedance: 26.8 and 38.1 rad/s
    for 31.4 rad/s at 1 kHz)."""
    pairs = []
    complex_poles = [s for s in poles if s.imag > 1e-6]
    for s in complex_poles:
        frequency = abs(s)
        pairs.append((frequency, -s.real / frequency, (s, s.conjugate())))
    real = sorted(float(s.real) for s in poles if abs(s.imag) <= 1e-6 and s.real < 0)
    for i, a in enumerate(real):
        for b in real[i + 1:]:
            frequency = float(np.sqrt(a * b))
            pairs.append((frequency, -(a + b) / (2.0 * frequency), (complex(a), complex(b))))
    return pairs


def find_mode(poles: np.ndarray, designed: DesignedMode) -> MeasuredMode:
    """The pole pair (:func:`pole_pairs`) nearest ``designed``, by the larger of its relative
    errors in ω and ζ."""
    def distance(pair):
        frequency, damping, _ = pair
        return max(abs(frequency / designed.frequency - 1.0),
                   abs(damping / designed.damping_ratio - 1.0))

    frequency, damping, pair = min(pole_pairs(poles), key=distance)
    return MeasuredMode(designed, frequency, damping, pair)
