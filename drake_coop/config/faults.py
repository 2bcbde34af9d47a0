"""Faults and model errors: what makes a real cell differ from the controller's model of it.

A scenario's ``faults`` section (:class:`FaultsConfig`) is all off by default, so the paper's
scenario is unchanged. Each fault is applied where it happens on real hardware
(:mod:`drake_coop.diagrams.cell`):

* :class:`SensorFaults`, in each hand's force/torque sensor: white noise, a constant bias, a slow
  linear drift and quantization, all in the *sensor's* frame (the hand's tool frame, where a real
  sensor's electronics work), and drop-outs, during which the sensor repeats its last reading.
  The controllers read the faulty wrench; the run is judged by the true one.
* :class:`ActuationFaults`, in each arm's drives: a delay of whole control ticks between the
  controller's torque and the joints, and a limit on the torque's rate of change.
* :class:`ModelErrors`, in the controller's *model* of the cell (the plant stays right): the
  ball's mass and inertia, where each hand grasps, the arms' link masses and the surface's
  height (the environment's stiffness and damping as modelled are the controller's own
  ``environment_model``).

Random faults (the noise, the drop-outs) are drawn from ``faults.seed``: the same scenario file
gives the same run, and the summary records the seed. Units are in the field names.
"""

import dataclasses as dc
import math

import numpy as np

from drake_coop.config.messages import show
from drake_coop.config.plant import PlantConfig
from drake_coop.config.validation import (
    is_finite_number,
    require_count,
    require_nonnegative,
    require_vector,
)
from drake_coop.errors import ConfigError


@dc.dataclass
class SensorFaults:
    """Faults of every hand's 6-axis force/torque sensor, in the sensor's frame [f; μ].

    ``noise_force_N`` / ``noise_moment_Nm``: σ of zero-mean white noise per axis, a fresh draw
    each control tick. ``bias_*``: a constant offset per axis. ``drift_*_per_s``: an offset that
    grows linearly from zero at t = 0 (thermal drift). ``quantization_*``: the resolution, each
    reading rounded to a multiple of it (0: none). ``dropout_rate_hz``: how often, on average
    (a Poisson process), a sensor drops out; during a drop-out of ``dropout_ticks`` control ticks
    it repeats its last good reading.
    """

    noise_force_N: float = 0.0
    noise_moment_Nm: float = 0.0
    bias_force_N: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    bias_moment_Nm: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    drift_force_N_per_s: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    drift_moment_Nm_per_s: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    quantization_force_N: float = 0.0
    quantization_moment_Nm: float = 0.0
    dropout_rate_hz: float = 0.0
    dropout_ticks: int = 0

    def active(self) -> bool:
        return self != SensorFaults()


@dc.dataclass
class ActuationFaults:
    """Faults of every arm's joint drives.

    ``delay_ticks``: whole control periods between the controller's torque and the joints (the
    bus and the drive's own loop). ``torque_rate_limit_Nm_per_s``: the most the applied torque
    of a joint may change per second (0: no limit).
    """

    delay_ticks: int = 0
    torque_rate_limit_Nm_per_s: float = 0.0

    def active(self) -> bool:
        return self != ActuationFaults()


@dc.dataclass
class ModelErrors:
    """How the controller's model of the cell differs from the plant.

    ``ball_mass_scale`` and ``ball_inertia_scale``: the model's ball mass and rotational inertia
    as multiples of the true ones. ``grasp_point_offset_mm``: added to every hand's grasp point
    in the model (ball frame, mm); the believed grasp frame points at the ball's centre from
    there (:func:`~drake_coop.config.plant.grasp_frame_pose`), so the offset also tilts it (2 mm
    on the 0.1 m ball: 20 mrad), and the tilt is what costs the internal wrench (docs/faults.md,
    "Faults and model errors"). ``link_mass_scale``: every link of the model's arms, mass and
    inertia, times this. ``environment_stiffness_scale`` / ``environment_damping_scale``: the
    controller's environment model (its ``environment_model``) times these.
    ``surface_height_offset_m``: where the model believes the surface, relative to the truth.
    """

    ball_mass_scale: float = 1.0
    ball_inertia_scale: float = 1.0
    grasp_point_offset_mm: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    link_mass_scale: float = 1.0
    surface_height_offset_m: float = 0.0

    def active(self) -> bool:
        return self != ModelErrors()


@dc.dataclass
class FaultsConfig:
    """Every fault of a scenario; all off by default (see the module docstring)."""

    sensors: SensorFaults = dc.field(default_factory=SensorFaults)
    actuation: ActuationFaults = dc.field(default_factory=ActuationFaults)
    model: ModelErrors = dc.field(default_factory=ModelErrors)
    seed: int = 0


#: Bounds a fault must stay in to mean something physical (checked by :func:`validate_faults`).
MAX_DELAY_TICKS = 50
SCALE_RANGE = (0.1, 10.0)
MAX_GRASP_OFFSET_MM = 20.0
MAX_SURFACE_OFFSET_M = 0.05


def validate_faults(faults: FaultsConfig, field: str = "faults") -> None:
    """Raise :class:`ConfigError` naming the field and its range if a fault is meaningless."""
    sensors = faults.sensors
    for name in ("noise_force_N", "noise_moment_Nm", "quantization_force_N",
                 "quantization_moment_Nm", "dropout_rate_hz"):
        require_nonnegative(f"{field}.sensors.{name}", getattr(sensors, name))
    for name in ("bias_force_N", "bias_moment_Nm", "drift_force_N_per_s",
                 "drift_moment_Nm_per_s"):
        require_vector(f"{field}.sensors.{name}", getattr(sensors, name), 3)
    require_count(f"{field}.sensors.dropout_ticks", sensors.dropout_ticks, 0, 1000)
    if (sensors.dropout_rate_hz > 0) != (sensors.dropout_ticks > 0):
        raise ConfigError(f"{field}.sensors.dropout_rate_hz = {show(sensors.dropout_rate_hz)} "
                          f"and {field}.sensors.dropout_ticks = {sensors.dropout_ticks}: give "
                          f"both (a drop-out needs a rate and a length) or neither")
    actuation = faults.actuation
    require_count(f"{field}.actuation.delay_ticks", actuation.delay_ticks, 0, MAX_DELAY_TICKS)
    require_nonnegative(f"{field}.actuation.torque_rate_limit_Nm_per_s",
                 actuation.torque_rate_limit_Nm_per_s)
    model = faults.model
    low, high = SCALE_RANGE
    for name in ("ball_mass_scale", "ball_inertia_scale", "link_mass_scale"):
        value = getattr(model, name)
        if not (is_finite_number(value) and low <= value <= high):
            raise ConfigError(f"{field}.model.{name} = {show(value)}: must be within "
                              f"[{low:g}, {high:g}] (a multiple of the true value)")
    offset = require_vector(f"{field}.model.grasp_point_offset_mm", model.grasp_point_offset_mm, 3)
    if np.linalg.norm(offset) > MAX_GRASP_OFFSET_MM:
        raise ConfigError(f"{field}.model.grasp_point_offset_mm = {show(offset)}: must be at "
                          f"most {MAX_GRASP_OFFSET_MM:g} mm long")
    if not (is_finite_number(model.surface_height_offset_m)
            and abs(model.surface_height_offset_m) <= MAX_SURFACE_OFFSET_M):
        raise ConfigError(f"{field}.model.surface_height_offset_m = "
                          f"{show(model.surface_height_offset_m)}: must be within "
                          f"[-{MAX_SURFACE_OFFSET_M:g}, {MAX_SURFACE_OFFSET_M:g}] m")
    require_count(f"{field}.seed", faults.seed, 0, 2**63 - 1)


def believed_plant(plant: PlantConfig, model: ModelErrors) -> PlantConfig:
    """The plant as the controller's model has it: ``plant`` with ``model``'s errors applied
    (the ball's mass, each grasp point, the surface's height; the link masses and the ball's
    inertia are applied where the models are built, :mod:`drake_coop.diagrams.cell`)."""
    if not model.active():
        return plant
    import copy

    believed = copy.deepcopy(plant)
    believed.ball.mass = plant.ball.mass * model.ball_mass_scale
    offset = np.asarray(model.grasp_point_offset_mm, dtype=float) * 1e-3
    for arm in believed.arms:
        arm.grasp_point = list(np.asarray(arm.grasp_point, dtype=float) + offset)
    believed.environment.height = plant.environment.height + model.surface_height_offset_m
    return believed


def noise_table(sigma: np.ndarray, ticks: int, arms: int, seed: int) -> np.ndarray:
    """White noise for every tick and sensor (ticks, arms, 6), N(0, σ²) per axis, from ``seed``
    (each sensor its own stream)."""
    generator = np.random.default_rng(np.random.SeedSequence([seed, 1]))
    return generator.standard_normal((ticks, arms, 6)) * np.asarray(sigma, dtype=float)


def dropout_table(rate_hz: float, length: int, ticks: int, arms: int, period: float,
                  seed: int) -> np.ndarray:
    """Which ticks each sensor repeats its last reading (ticks, arms) bool: drop-outs start as a
    Poisson process of ``rate_hz`` and last ``length`` ticks each, from ``seed``."""
    dropped = np.zeros((ticks, arms), dtype=bool)
    if rate_hz <= 0 or length <= 0:
        return dropped
    generator = np.random.default_rng(np.random.SeedSequence([seed, 2]))
    starts = generator.random((ticks, arms)) < -math.expm1(-rate_hz * period)
    for tick, arm in zip(*np.nonzero(starts), strict=True):
        dropped[tick:tick + length, arm] = True
    return dropped


