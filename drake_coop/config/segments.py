"""A task as a sequence of segments: what each segment commands at its end, checked and planned.

A segment (``task.segments[i]``, :class:`SegmentConfig`) lasts ``duration`` s (or ends at
``end_time``) and states what holds at its end: the object's position (``position``, world, m;
left out: where the previous segment left it), its orientation, either as a turn about a world
axis through the object's origin (``turn: {axis: [0, 0, 1], deg: 30}``) or as the orientation it
ends at in the world (``orientation: !Rpy {deg: [0, 20, 0]}`` or ``!AngleAxis {angle_deg: 30,
axis: [0, 0, 1]}``, as Drake's ``schema.Rotation`` reads them: it turns about the fixed world
axis of R_end R_startᵀ; left out: no turn), the speed along its path at its start and at its end
(``start_speed``, ``end_speed``, m/s; both 0: the minimum-jerk motion, rest to rest), the total
squeeze (``squeeze``) and the contact force (``contact``), each ``{force: N, ramp: s}``: the
level at the segment's end, reached on a minimum-jerk ramp over the segment's first ``ramp`` s
(left out: the whole segment; a force left out keeps the previous segment's level; both start at
0).

Position and turn share one quintic timing law s(t) per segment (:func:`~drake_coop.math.
trajectories.quintic_between`), so the velocity and the acceleration are continuous across a
boundary where the speeds at it agree (the acceleration is zero at every boundary); a segment
that ends moving and a next one that starts at rest make a touchdown (the surface stops the
object, as the paper's landing).

The surface is level at ``plant.environment.height``: a segment's end is *on the surface* when the
ball's lowest point is on it. A contact force is commanded only on the surface: a segment with
a contact force at its start or its end starts and ends there, and a segment that leaves the
surface starts with no contact force (the force is ramped to zero in an earlier segment, before
the object leaves). A segment that moves on the surface under a contact force *slides* (its
forces hold: they change in segments that hold still); it is judged over its whole length
(:func:`drake_coop.results.summarize`).

:func:`plan_segments` resolves the segments into :class:`PlannedSegment` (times, poses, rates,
force levels) for the commanded task, the verdicts and the figures; :func:`validate_segments`
refuses a task that cannot be commanded, naming the field and its allowed range.
"""

import dataclasses as dc
import math

import numpy as np
from pydrake.common import schema
from pydrake.common.eigen_geometry import AngleAxis

from drake_coop.config.messages import show
from drake_coop.config.plant import COMMANDED_FORCE_LIMITS, require_commanded_force
from drake_coop.config.schema import KEEPS_DEFAULT
from drake_coop.config.validation import is_number, require_vector
from drake_coop.errors import ConfigError
from drake_coop.math.impedance import rotation_from_rotation_vector
from drake_coop.math.trajectories import end_rate_range

#: The shortest segment (s): each is judged over its last SUMMARY_WINDOW (50 ms).
MIN_SEGMENT_S = 0.05
#: The most segments in a task.
MAX_SEGMENTS = 100
#: Two ends of a segment this close (m) are one point: the segment does not move.
SAME_POINT_M = 1e-9
#: A ball this close (m) to the surface is on it.
ON_SURFACE_M = 1e-6
#: The largest turn of one segment (deg): the angle/axis error needs |θ| < 90°.
MAX_TURN_DEG = 90.0


@dc.dataclass
class TurnConfig:
    """A turn by ``deg`` degrees about ``axis`` (world; any length but zero), about the object's
    origin, over the segment."""

    axis: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 1.0])
    deg: float = 0.0


@dc.dataclass
class ForceConfig:
    """A force level (N) at the segment's end, reached on a minimum-jerk ramp over the
    segment's first ``ramp`` s (null or left out: the whole segment)."""

    force: float = 0.0
    ramp: float | None = None


@dc.dataclass
class SegmentConfig:
    """One segment of a task (module docstring): exactly one of ``duration`` and ``end_time``;
    ``position`` (3, m), ``turn`` or ``orientation`` (at most one), ``squeeze`` and ``contact``
    may be left out (nothing changes);
    ``start_speed`` and ``end_speed`` (m/s along the path, default 0: minimum jerk)."""

    name: str = "segment"
    duration: float | None = None
    end_time: float | None = None
    position: list[float] | None = None
    turn: TurnConfig | None = None
    orientation: schema.Rotation.Rpy | schema.Rotation.AngleAxis | None = dc.field(
        default=None, metadata={KEEPS_DEFAULT: True})
    start_speed: float = dc.field(default=0.0, metadata={KEEPS_DEFAULT: True})
    end_speed: float = dc.field(default=0.0, metadata={KEEPS_DEFAULT: True})
    squeeze: ForceConfig | None = None
    contact: ForceConfig | None = None


@dc.dataclass(frozen=True)
class PlannedSegment:
    """A segment resolved: its times (s), its path from ``p_start`` (displacement ``dp``) and its
    turn (rotation vector θk, world) from ``R_start``, its timing law's end rates v̂ (ds/dτ), the
    total squeeze and the contact force (N) at its start and end and when their ramps end, and
    whether its ends are on the surface."""

    index: int
    name: str
    start: float
    end: float
    p_start: np.ndarray
    R_start: np.ndarray
    dp: np.ndarray
    rotation: np.ndarray
    start_rate: float
    end_rate: float
    squeeze_from: float
    squeeze_to: float
    squeeze_ramp_end: float
    contact_from: float
    contact_to: float
    contact_ramp_end: float
    on_surface_start: bool
    on_surface_end: bool

    @property
    def field(self) -> str:
        return f"task.segments[{self.index}]"

    @property
    def moves(self) -> bool:
        """Whether the commanded pose changes over the segment."""
        return bool(np.linalg.norm(self.dp) > SAME_POINT_M or np.linalg.norm(self.rotation) > 0)

    @property
    def slides(self) -> bool:
        """Whether it moves on the surface under a contact force (judged over its whole
        length)."""
        return self.moves and (self.contact_from > 0 or self.contact_to > 0)

    @property
    def kind(self) -> str:
        """``contact`` (a contact force commanded at its end), ``touch`` (on the surface with no
        contact force) or ``free`` (off the surface at its end)."""
        if self.contact_to > 0:
            return "contact"
        return "touch" if self.on_surface_end else "free"


def plan_segments(task, plant) -> list[PlannedSegment]:
    """The segments of ``task`` (a :class:`~drake_coop.config.scenario.TaskConfig` with
    segments) resolved against ``plant`` (its ball's initial pose, radius and the surface);
    assumes :func:`validate_segments` passed (it calls this, refusing what does not resolve)."""
    X_WO = plant.ball.initial_pose.GetDeterministicValue()
    p = X_WO.translation()
    R = X_WO.rotation().matrix()
    start, squeeze, contact = 0.0, 0.0, 0.0
    planned = []
    for index, segment in enumerate(task.segments):
        end = start + segment.duration if segment.end_time is None else segment.end_time
        dp = (np.zeros(3) if segment.position is None
              else np.asarray(segment.position, dtype=float) - p)
        rotation = np.zeros(3)
        if segment.turn is not None and segment.turn.deg != 0:
            axis = np.asarray(segment.turn.axis, dtype=float)
            rotation = math.radians(segment.turn.deg) * axis / np.linalg.norm(axis)
        elif segment.orientation is not None:
            rotation = rotation_vector_between(
                R, schema.Rotation(value=segment.orientation).GetDeterministicValue().matrix())
        length = float(np.linalg.norm(dp))
        duration = end - start
        rates = [speed * duration / length if length > SAME_POINT_M and speed else 0.0
                 for speed in (segment.start_speed, segment.end_speed)]
        squeeze_to = squeeze if segment.squeeze is None else segment.squeeze.force
        contact_to = contact if segment.contact is None else segment.contact.force
        planned.append(PlannedSegment(
            index=index, name=segment.name, start=start, end=end, p_start=p, R_start=R,
            dp=dp, rotation=rotation, start_rate=rates[0], end_rate=rates[1],
            squeeze_from=squeeze, squeeze_to=squeeze_to,
            squeeze_ramp_end=_ramp_end(segment.squeeze, start, end),
            contact_from=contact, contact_to=contact_to,
            contact_ramp_end=_ramp_end(segment.contact, start, end),
            on_surface_start=_on_surface(p, plant), on_surface_end=_on_surface(p + dp, plant)))
        p = p + dp
        R = rotation_from_rotation_vector(rotation) @ R
        start, squeeze, contact = end, squeeze_to, contact_to
    return planned


def rotation_vector_between(R_start: np.ndarray, R_end: np.ndarray) -> np.ndarray:
    """θk (world) with exp(Λ(θk)) R_start = R_end: the angle/axis of R_end R_startᵀ."""
    relative = AngleAxis(R_end @ R_start.T)
    return relative.angle() * relative.axis()


def _ramp_end(force: ForceConfig | None, start: float, end: float) -> float:
    if force is None or force.ramp is None:
        return end
    return start + force.ramp


def _on_surface(position: np.ndarray, plant) -> bool:
    return abs(position[2] - plant.ball.radius - plant.environment.height) <= ON_SURFACE_M


def task_end(task) -> float:
    """When the last segment ends (s)."""
    return plan_times(task)[-1][1]


def plan_times(task) -> list[tuple[float, float]]:
    """(start, end) of every segment (s)."""
    times, start = [], 0.0
    for segment in task.segments:
        end = start + segment.duration if segment.end_time is None else segment.end_time
        times.append((start, end))
        start = end
    return times


def motion_span(planned: list[PlannedSegment]) -> tuple[float, float]:
    """(start, end) of the commanded motion: from 0 to the end of the last segment that moves
    (the first segment's end when none moves)."""
    moving = [segment for segment in planned if segment.moves]
    return 0.0, (moving[-1].end if moving else planned[0].end)


def validate_segments(task, plant, duration: float) -> list[PlannedSegment]:
    """Refuse, naming the field and its allowed range, segments that cannot be commanded
    (module docstring); ``duration`` is the run's (``simulation.duration``). Returns the plan."""
    segments = task.segments
    if len(segments) > MAX_SEGMENTS:
        raise ConfigError(f"task.segments: {len(segments)} segments; at most {MAX_SEGMENTS}")
    names = set()
    start = 0.0
    for index, segment in enumerate(segments):
        field = f"task.segments[{index}]"
        if not segment.name.isidentifier():
            raise ConfigError(f"{field}.name = {show(segment.name)}: must be an identifier "
                              f"(letters, digits and _, not starting with a digit)")
        if segment.name in names:
            raise ConfigError(f"{field}.name = {show(segment.name)}: must be unique (another "
                              f"segment has it)")
        names.add(segment.name)
        if (segment.duration is None) == (segment.end_time is None):
            raise ConfigError(f"{field}: give exactly one of duration and end_time")
        if segment.duration is not None:
            _require_number(f"{field}.duration", segment.duration)
            end = start + segment.duration
            if not segment.duration >= MIN_SEGMENT_S:
                raise ConfigError(f"{field}.duration = {show(segment.duration)}: must be at "
                                  f"least {MIN_SEGMENT_S:g} s (a segment is judged over its "
                                  f"last {MIN_SEGMENT_S:g} s)")
        else:
            _require_number(f"{field}.end_time", segment.end_time)
            end = segment.end_time
            if not end - start >= MIN_SEGMENT_S - 1e-12:
                raise ConfigError(f"{field}.end_time = {show(end)}: must be at least "
                                  f"{start:g} + {MIN_SEGMENT_S:g} s (the previous segment ends "
                                  f"at {start:g} s; a segment lasts at least {MIN_SEGMENT_S:g} s)")
        if segment.position is not None:
            require_vector(f"{field}.position", segment.position, 3)
        if segment.turn is not None:
            axis = require_vector(f"{field}.turn.axis", segment.turn.axis, 3)
            if np.linalg.norm(axis) < 1e-9:
                raise ConfigError(f"{field}.turn.axis: must not be zero")
            _require_number(f"{field}.turn.deg", segment.turn.deg)
            if not abs(segment.turn.deg) < MAX_TURN_DEG:
                raise ConfigError(f"{field}.turn.deg = {show(segment.turn.deg)}: must be within "
                                  f"(-{MAX_TURN_DEG:g}, {MAX_TURN_DEG:g}) deg (the angle/axis "
                                  f"error needs |θ| < 90°)")
        if segment.orientation is not None:
            if segment.turn is not None:
                raise ConfigError(f"{field}: give at most one of turn and orientation")
        for name in ("start_speed", "end_speed"):
            value = getattr(segment, name)
            _require_number(f"{field}.{name}", value)
            if value < 0:
                raise ConfigError(f"{field}.{name} = {show(value)}: must be a speed >= 0 m/s")
        for name in ("squeeze", "contact"):
            force = getattr(segment, name)
            if force is None:
                continue
            _require_number(f"{field}.{name}.force", force.force)
            if force.force < 0:
                raise ConfigError(f"{field}.{name}.force = {show(force.force)}: must be a "
                                  f"force >= 0 N")
            require_commanded_force(f"{field}.{name}.force", force.force,
                                    COMMANDED_FORCE_LIMITS[name], plant)
            if force.ramp is not None:
                _require_number(f"{field}.{name}.ramp", force.ramp)
                if not 1e-6 <= force.ramp <= end - start + 1e-12:
                    raise ConfigError(f"{field}.{name}.ramp = {show(force.ramp)}: must be within "
                                      f"[1e-06, {end - start:g}] s (the segment's length)")
        start = end
    if not segments:
        return []
    if start > duration + 1e-12:
        raise ConfigError(f"simulation.duration = {show(duration)}: must be at least the end "
                          f"of the last segment, {start:g} s")
    planned = plan_segments(task, plant)
    previous = None
    for segment in planned:
        _check_segment(segment, previous, task.segments[segment.index], plant)
        previous = segment
    return planned


def _check_segment(segment: PlannedSegment, previous, config: SegmentConfig, plant) -> None:
    field = segment.field
    end = segment.p_start + segment.dp
    bottom = end[2] - plant.ball.radius
    height = plant.environment.height
    if bottom < height - ON_SURFACE_M:
        raise ConfigError(f"{field}.position = {show(config.position)}: the ball's lowest point "
                          f"would be at z = {bottom:.4g} m, below the surface at {height:g} m; "
                          f"command z = {height + plant.ball.radius:g} m (on the surface) and "
                          f"the force with {field}.contact")
    turn = math.degrees(float(np.linalg.norm(segment.rotation)))
    if config.orientation is not None and not turn < MAX_TURN_DEG:
        raise ConfigError(f"{field}.orientation: turns the object by {turn:.4g} deg from where "
                          f"the previous segment leaves it; must be less than {MAX_TURN_DEG:g} "
                          f"deg (the angle/axis error needs |θ| < 90°)")
    length = float(np.linalg.norm(segment.dp))
    for name, speed in (("start_speed", config.start_speed), ("end_speed", config.end_speed)):
        if speed > 0 and length <= SAME_POINT_M:
            raise ConfigError(f"{field}.{name} = {show(speed)}: must be 0, the segment does not "
                              f"move its position (a turn in place has no path speed)")
    low, high = end_rate_range(segment.start_rate)
    if not low <= segment.end_rate <= high:
        duration = segment.end - segment.start
        scale = length / duration
        raise ConfigError(f"{field}.end_speed = {show(config.end_speed)}: must be within "
                          f"[{low * scale:.4g}, {high * scale:.4g}] m/s with start_speed = "
                          f"{show(config.start_speed)} over {length:.4g} m in {duration:.4g} s "
                          f"(outside, the motion would overshoot and come back)")
    if segment.start_rate > 0:
        # The velocity is continuous only where it is the previous segment's at its end.
        velocity = segment.start_rate / (segment.end - segment.start) * np.concatenate(
            (segment.dp, segment.rotation))
        before = (np.zeros(6) if previous is None else
                  previous.end_rate / (previous.end - previous.start)
                  * np.concatenate((previous.dp, previous.rotation)))
        if np.linalg.norm(velocity - before) > 1e-6 * max(1.0, np.linalg.norm(velocity)):
            raise ConfigError(
                f"{field}.start_speed = {show(config.start_speed)}: must continue the previous "
                f"segment's motion (its end_speed, the same direction and turn rate): the "
                f"commanded velocity would jump from {_speed(before)} to {_speed(velocity)}")
    touches = segment.contact_from > 0 or segment.contact_to > 0
    if touches and not (segment.on_surface_start and segment.on_surface_end):
        where = "starts" if not segment.on_surface_start else "ends"
        raise ConfigError(
            f"{field}.contact: a contact force is commanded only on the surface, and this "
            f"segment {where} off it (the ball on the surface: position z = "
            f"{height + plant.ball.radius:g} m; ramp the force to 0 in an earlier segment "
            f"before leaving the surface)")
    if segment.slides and (segment.contact_to != segment.contact_from
                           or segment.squeeze_to != segment.squeeze_from):
        name = "contact" if segment.contact_to != segment.contact_from else "squeeze"
        raise ConfigError(f"{field}.{name}: a segment that moves on the surface under a contact "
                          f"force keeps its forces (change them in a segment that holds still)")


def _speed(velocity: np.ndarray) -> str:
    return (f"{np.linalg.norm(velocity[:3]):.4g} m/s, {np.linalg.norm(velocity[3:]):.4g} "
            f"rad/s")


def _require_number(field: str, value) -> None:
    if not is_number(value) or not math.isfinite(value):
        raise ConfigError(f"{field} = {show(value)}: must be a finite number")
