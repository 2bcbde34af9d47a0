"""The F/T sensors' faults: what each sensor reports instead of the wrench it feels.

:class:`SensorFaultInjector` sits between :class:`~drake_coop.systems.ForceTorqueSensors` (the
true h_i) and the controllers. Per hand, in the sensor's frame A (the tool frame, where a real
sensor's electronics work), at control tick k (time t_k = k T):

    h_A = R_WAᵀ h_i + b + ḃ t_k + n_k,       (bias b, drift ḃ, white noise n_k ~ N(0, σ²))
    h_A ← q · round(h_A / q)                  (quantization q, per axis; none where q = 0)
    reported h_i = R_WA h_A                   (back into world, as the controllers expect)

and during a drop-out the sensor repeats its last good report. The noise and the drop-out
schedule are drawn once from the scenario's seed (:mod:`drake_coop.config.faults`), so a run is
reproducible and two contexts of one diagram see the same faults.

The report is a direct function of the true wrench at the tick (no extra delay): the last good
report, which a drop-out repeats, is this system's discrete state, updated every tick.
"""

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_coop.math.spatial import ANGULAR, LINEAR, SPATIAL_SIZE


class SensorFaultInjector(LeafSystem):
    """What n faulty F/T sensors report.

    .. pydrake_system::

        name: SensorFaultInjector
        input_ports:
        - arm1_true_wrench
        - arm1_sensor_rotation
        - ...
        output_ports:
        - arm1_measured_wrench
        - ...

    ``<arm>_true_wrench`` h_i (6, [f; μ], world); ``<arm>_sensor_rotation`` R_WA (9, row-major)
    of the sensor's frame; ``<arm>_measured_wrench`` what the sensor reports (6, world).
    ``offset`` is b (6, [f; μ], sensor frame), ``drift`` ḃ (6, per s), ``quantization`` q (6),
    ``noise`` n (ticks, arms, 6) and ``dropped`` (ticks, arms) the drop-out schedule; past the
    tables' last tick the last row holds.
    """

    def __init__(self, arms: list[str], period: float, offset, drift, quantization,
                 noise: np.ndarray, dropped: np.ndarray, name: str = "sensor_faults"):
        super().__init__()
        self.set_name(name)
        self._period = period
        self._offset = np.asarray(offset, dtype=float).reshape(SPATIAL_SIZE)
        self._drift = np.asarray(drift, dtype=float).reshape(SPATIAL_SIZE)
        self._quantization = np.asarray(quantization, dtype=float).reshape(SPATIAL_SIZE)
        self._noise = np.asarray(noise, dtype=float)
        self._dropped = np.asarray(dropped, dtype=bool)
        if self._noise.shape != (len(self._dropped), len(arms), SPATIAL_SIZE):
            raise ValueError(f"{name}: noise must be (ticks, {len(arms)}, 6) and dropped (ticks, "
                             f"{len(arms)}); got {self._noise.shape} and {self._dropped.shape}")
        self._wrenches, self._rotations = [], []
        for arm in arms:
            self._wrenches.append(self.DeclareVectorInputPort(f"{arm}_true_wrench",
                                                              SPATIAL_SIZE))
            self._rotations.append(self.DeclareVectorInputPort(f"{arm}_sensor_rotation", 9))
        #: the last good report of every sensor (6n), repeated during a drop-out
        self._last = self.DeclareDiscreteState(SPATIAL_SIZE * len(arms))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        for i, arm in enumerate(arms):
            self.DeclareVectorOutputPort(
                f"{arm}_measured_wrench", SPATIAL_SIZE,
                lambda context, output, i=i: output.SetFromVector(self._report(context, i)))

    def _tick(self, context) -> int:
        return min(int(np.floor(context.get_time() / self._period + 1e-6)),
                   len(self._dropped) - 1)

    def _fresh(self, context, i: int, tick: int) -> np.ndarray:
        R_WA = self._rotations[i].Eval(context).reshape(3, 3)
        h = self._wrenches[i].Eval(context)
        in_sensor = np.concatenate((R_WA.T @ h[LINEAR], R_WA.T @ h[ANGULAR]))
        in_sensor += self._offset + self._drift * (tick * self._period) + self._noise[tick, i]
        q = self._quantization
        in_sensor = np.where(q > 0, np.round(in_sensor / np.where(q > 0, q, 1.0)) * q, in_sensor)
        return np.concatenate((R_WA @ in_sensor[LINEAR], R_WA @ in_sensor[ANGULAR]))

    def _report(self, context, i: int) -> np.ndarray:
        tick = self._tick(context)
        if self._dropped[tick, i]:
            return context.get_discrete_state(self._last).value()[SPATIAL_SIZE * i:
                                                                  SPATIAL_SIZE * (i + 1)].copy()
        return self._fresh(context, i, tick)

    def _update(self, context, discrete_state) -> None:
        last = discrete_state.get_mutable_vector(self._last)
        tick = self._tick(context)
        for i in range(len(self._wrenches)):
            if not self._dropped[tick, i]:
                last.get_mutable_value()[SPATIAL_SIZE * i:SPATIAL_SIZE * (i + 1)] = \
                    self._fresh(context, i, tick)
