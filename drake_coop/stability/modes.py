"""The sampled closed loop's modes: its multipliers as continuous-time poles against the modes
the gains design (:func:`find_mode`), and the dominant modes of a loop held where a check holds
it, each with the states its eigenvector moves most (:func:`held_loop_modes`: what a radius at
or above 1 is made of, ``drake-coop modes``).
"""

import dataclasses as dc
import math

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drake_coop.config.controllers import controller_name
from drake_coop.config.scenario import Scenario
from drake_coop.diagrams.controllers.base import DesignedMode
from drake_coop.diagrams.integration import resolve_simulator_config
from drake_coop.diagrams.scenario_diagram import ScenarioDiagram, build_diagram
from drake_coop.errors import ConfigError
from drake_coop.stability.holds import (
    HELD_LOOP_FAILURES,
    commanded_pose,
    deterministic,
    end_of_motion_hold,
    end_of_motion_pose,
    held_context,
)
from drake_coop.stability.multipliers import (
    REDUNDANT_TOLERANCE,
    PeriodMap,
    closed_loop_multipliers,
    primed_context,
    spectral_radius,
)

#: Multipliers this small belong to states a tick overwrites: no pole (:func:`continuous_poles`).
ZERO_MULTIPLIER = 1e-12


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
                          & (np.abs(multipliers) > ZERO_MULTIPLIER)]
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


def closed_loop_poles(scenario: Scenario, time: float = 0.0) -> np.ndarray:
    """The sampled loop's modes as continuous-time poles s = ln μ / T (rad/s,
    :func:`continuous_poles`), linearized along ``scenario``'s own run at the control tick
    nearest ``time`` (0: the initial hold)."""
    built = build_diagram(scenario)
    context, config = run_to_tick(built, time)
    period = built.controller.period
    return continuous_poles(closed_loop_multipliers(built.diagram, context, period, config),
                            period)


def run_to_tick(built: ScenarioDiagram, time: float):
    """(context, simulator config) of ``built``'s own run at the control tick nearest ``time``,
    just before that tick's update, as the one-tick map wants it (the final hold's state)."""
    period = built.controller.period
    config = resolve_simulator_config(built.diagram, period,
                                      built.scenario.simulation.simulator,
                                      context=built.create_context())
    simulator = Simulator(built.diagram, built.create_context())
    ApplySimulatorConfig(config, simulator)
    simulator.Initialize()
    tick = period * round(time / period)
    if tick > 0:
        simulator.AdvanceTo(tick)
    return simulator.get_context(), config


@dc.dataclass(frozen=True)
class HeldMode:
    """One mode of a held loop: its multiplier μ, its pole s = ln μ / T (rad/s), and the
    tangent coordinates its eigenvector moves most, largest first, each with its component
    scaled so that the largest is 1 (:meth:`~drake_coop.stability.multipliers.PeriodMap.
    coordinate_names`)."""

    multiplier: complex
    pole: complex
    components: tuple[tuple[str, complex], ...]


@dc.dataclass(frozen=True)
class HeldLoopModes:
    """What :func:`held_loop_modes` found: where the loop was held, its spectral radius and
    size, and its dominant modes (a complex pair counted once, by its member of positive
    imaginary part)."""

    where: str
    radius: float
    coordinates: int
    modes: tuple[HeldMode, ...]


#: Where :func:`held_loop_modes` holds the loop, as the run's checks do.
HOLDS = ("initial", "path", "end", "final")


def dominant_modes(period_map: PeriodMap, period: float, count: int = 3,
                   components: int = 6, jacobian: np.ndarray | None = None
                   ) -> tuple[list[HeldMode], np.ndarray]:
    """The ``count`` modes of largest |μ| of ``period_map``'s Jacobian (``jacobian``, if it is
    taken already), multipliers within :data:`REDUNDANT_TOLERANCE` of 1 left out as
    :func:`~drake_coop.stability.multipliers.spectral_radius` leaves them, each with its
    ``components`` largest eigenvector components named, among the coordinates whose column is
    not zero (a coordinate the tick overwrites, a held torque, follows the others); and all the
    Jacobian's multipliers. The components are in each coordinate's own unit (rad, m, rad/s,
    m/s: a mode's velocities are |s| times its positions), and the eigenvectors of a repeated
    multiplier (two symmetric tilts) are any basis of their eigenspace."""
    jacobian = period_map.jacobian() if jacobian is None else jacobian
    values, vectors = np.linalg.eig(jacobian)
    names = period_map.coordinate_names()
    # A coordinate the tick overwrites (a held torque: its column is zero) is a function of
    # the others along every mode, in its own units (N m against rad): it is not ranked, and
    # the multipliers of 0 its columns give (no dynamics, no pole) are left out.
    ranked = np.flatnonzero(np.any(jacobian != 0.0, axis=0))
    modes = []
    for i in np.argsort(-np.abs(values)):
        if (abs(values[i] - 1.0) <= REDUNDANT_TOLERANCE or values[i].imag < 0.0
                or abs(values[i]) <= ZERO_MULTIPLIER):
            continue
        part = vectors[ranked, i]
        if np.max(np.abs(part)) <= 1e-12 * np.max(np.abs(vectors[:, i])):
            continue
        vector = part / part[np.argmax(np.abs(part))]
        largest = np.argsort(-np.abs(vector))[:components]
        modes.append(HeldMode(complex(values[i]), complex(np.log(complex(values[i])) / period),
                              tuple((names[ranked[j]], complex(vector[j])) for j in largest)))
        if len(modes) == count:
            break
    return modes, values


def held_loop_modes(scenario: Scenario, hold: str = "initial", time: float | None = None,
                    count: int = 3, components: int = 6) -> HeldLoopModes:
    """The dominant modes (:func:`dominant_modes`) of ``scenario``'s loop held as its checks
    hold it, without the sensors' noise (:func:`~drake_coop.stability.holds.deterministic`; the
    run's own final hold, taken on its noisy state, then differs): ``"initial"`` at the start;
    ``"path"`` at rest on the commanded pose of ``time`` (the control tick nearest it), with the
    squeeze commanded then in the sensors for a controller that squeezes; ``"end"`` at the end
    of the motion, pressing as its check does; ``"final"`` at the state the run reaches at the
    control tick nearest ``time`` (default: the run's end, the final hold). ``"path"`` and
    ``"end"`` need a controller whose registry entry re-poses it (``rest_at``; every shipped
    one). ``scenario`` is trusted to be valid."""
    if hold not in HOLDS:
        raise ConfigError(f"hold = {hold!r}: must be one of {', '.join(HOLDS)}")
    duration = scenario.simulation.duration
    if time is not None and hold not in ("path", "final"):
        raise ConfigError(f"time = {time:g} s: only a path or final hold takes a time")
    if time is not None and not (math.isfinite(time) and 0.0 <= time <= duration):
        raise ConfigError(f"time = {time:g} s: must be within [0, simulation.duration = "
                          f"{duration:g}] s")
    if hold == "path" and time is None:
        raise ConfigError("hold = path: give the time of the commanded pose")
    built = build_diagram(deterministic(scenario))
    if hold in ("path", "end") and built.entry.rest_at is None:
        raise ConfigError(f"hold = {hold}: {controller_name(scenario.controller)} cannot be "
                          f"held at a pose (its registry entry has no rest_at); hold it initial "
                          f"or final")
    try:
        return _held_loop_modes(built, hold, time, count, components)
    except (RuntimeError, np.linalg.LinAlgError) as failure:  # HELD_LOOP_FAILURES among them
        if not isinstance(failure, HELD_LOOP_FAILURES) and "non-finite" not in str(failure):
            raise  # a bug, not the design
        name = controller_name(scenario.controller)
        what = (f"the run of {name} fails before it gets there" if hold == "final" else
                f"the loop of {name} held there fails")
        raise ConfigError(f"hold = {hold}: {what}: {failure}") from failure


def _held_loop_modes(built: ScenarioDiagram, hold: str, time: float | None, count: int,
                     components: int) -> HeldLoopModes:
    period = built.controller.period
    if hold == "final":
        context, config = run_to_tick(built, built.scenario.simulation.duration
                                      if time is None else time)
        where = f"the run's state at t = {context.get_time():g} s"
    else:
        if hold == "initial":
            context, where = built.create_context(), "the initial hold (t = 0)"
        elif hold == "path":
            tick = period * round(time / period)
            context = held_context(built, commanded_pose(built, tick), tick)
            where = f"the commanded pose of t = {tick:g} s" + (
                ", the squeeze commanded then in the sensors" if built.entry.squeezes else "")
        else:
            at, depth = end_of_motion_hold(built)
            context = held_context(built, end_of_motion_pose(built), at, depth)
            where = (f"the end of the motion (t = {at:g} s" +
                     (f", pressed {depth * 1e3:.3g} mm into the surface)" if depth else ")"))
        config = resolve_simulator_config(built.diagram, period,
                                          built.scenario.simulation.simulator, context=context)
        context = primed_context(built.diagram, config, context)
    period_map = PeriodMap(built.diagram, context, period, config)
    jacobian = period_map.jacobian()
    modes, multipliers = dominant_modes(period_map, period, count, components, jacobian)
    return HeldLoopModes(where, spectral_radius(multipliers), jacobian.shape[0], tuple(modes))


def _complex(value: complex, digits: int) -> str:
    if abs(value.imag) < 0.5 * 10.0 ** -digits:
        return f"{value.real:.{digits}f}"
    return f"{value.real:.{digits}f} ± {abs(value.imag):.{digits}f}j"


def format_modes(found: HeldLoopModes) -> str:
    """``found`` as ``drake-coop modes`` prints it: where the loop was held, its radius, and per
    mode its multiplier, |μ|, pole and the coordinates it moves most (a real component signed, a
    complex one as its modulus and phase)."""
    lines = [f"the loop held at {found.where}: {found.coordinates} coordinates, one-tick "
             f"spectral radius {found.radius:.6f}"]
    for mode in found.modes:
        lines.append(f"  μ = {_complex(mode.multiplier, 6)}  |μ| = {abs(mode.multiplier):.6f}  "
                     f"s = ln μ / T = {_complex(mode.pole, 3)} rad/s")
        for name, component in mode.components:
            shown = (f"{component.real:+.2f}" if abs(component.imag) < 1e-9 else
                     f"{abs(component):.2f} at {np.degrees(np.angle(component)):+.0f}°")
            lines.append(f"      {shown:>14}  {name}")
    return "\n".join(lines)
