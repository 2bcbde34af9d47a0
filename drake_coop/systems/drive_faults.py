"""The drives' faults: a delay of whole ticks, and a limit on the torque's rate of change.

Both sit between a controller's ``joint_torque`` and the plant's actuation input
(:mod:`drake_coop.diagrams.cell`) and tick with the controllers. Each output is a direct function
of the command at the tick and of the system's discrete state (what it applied before), so
neither adds a delay of its own: with ``delay_ticks = k`` the joints get the command of k ticks
ago, exactly.

At the start there is no earlier command: the first command is applied (a cell at rest under its
holding torque stays at rest; a real drive would hold its brake or last torque).
"""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class TorqueDelay(LeafSystem):
    """The command of ``ticks`` control periods ago.

    .. pydrake_system::

        name: TorqueDelay
        input_ports:
        - commanded_torque
        output_ports:
        - torque

    The state is the last ``ticks`` commands (oldest first) and whether it is filled yet; at each
    tick after the first the command of the period that just ended is pushed in (the first
    filling the line; until then the command passes straight through).
    """

    def __init__(self, size: int, ticks: int, period: float, name: str = "torque_delay"):
        super().__init__()
        if ticks < 1:
            raise ValueError(f"{name}: ticks = {ticks} must be >= 1")
        self.set_name(name)
        self._size, self._ticks, self._period = size, ticks, period
        self._command = self.DeclareVectorInputPort("commanded_torque", size)
        self._buffer = self.DeclareDiscreteState(size * ticks + 1)  # [..., filled]
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("torque", BasicVector(size), self._output)

    def prime(self, context) -> None:
        """Fill the line in ``context`` with the current command, as if the drive had been
        applying it for ``ticks`` periods: an empty line passes the command straight through,
        so a linearization there would see no delay (:mod:`drake_coop.stability.multipliers` primes
        every system that has this method before it linearizes at rest)."""
        buffer = np.append(np.tile(self._command.Eval(context), self._ticks), 1.0)
        context.get_mutable_discrete_state(self._buffer).set_value(buffer)

    def _output(self, context, output) -> None:
        buffer = context.get_discrete_state(self._buffer).value()
        if not _flag(buffer):  # not filled yet
            output.SetFromVector(self._command.Eval(context))
        else:
            output.SetFromVector(buffer[:self._size])

    def _update(self, context, discrete_state) -> None:
        buffer = discrete_state.get_mutable_vector(self._buffer).get_mutable_value()
        if not _flag(buffer) and context.get_time() < 0.5 * self._period:
            return  # no period has ended yet (unless primed: the line holds the past already)
        command = self._command.Eval(context)  # the command of the period that just ended
        size = self._size
        if not _flag(buffer):
            buffer[:-1] = np.tile(command, self._ticks)
            buffer[-1] = 1.0
        else:
            buffer[:-1 - size] = buffer[size:-1].copy()
            buffer[-1 - size:-1] = command


class TorqueRateLimiter(LeafSystem):
    """A drive whose torque changes by at most ``rate`` N m/s per joint.

    .. pydrake_system::

        name: TorqueRateLimiter
        input_ports:
        - commanded_torque
        output_ports:
        - torque

    Over each control period the output is the torque applied over the one before, moved towards
    the command by at most ``rate`` · ``period``; the state is that earlier torque.
    """

    def __init__(self, size: int, rate: float, period: float, name: str = "torque_rate_limit"):
        super().__init__()
        self.set_name(name)
        self._size, self._period, self._step = size, period, rate * period
        self._command = self.DeclareVectorInputPort("commanded_torque", size)
        self._applied = self.DeclareDiscreteState(size + 1)  # [torque, started]
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("torque", BasicVector(size), self._output)

    def prime(self, context) -> None:
        """Start the limiter in ``context`` at the current command (see TorqueDelay.prime)."""
        context.get_mutable_discrete_state(self._applied).set_value(
            np.append(self._command.Eval(context), 1.0))

    def _limited(self, context) -> np.ndarray:
        state = context.get_discrete_state(self._applied).value()
        command = self._command.Eval(context)
        if not _flag(state):  # not started
            return command.copy()
        last = state[:self._size]
        return last + np.clip(command - last, -self._step, self._step)

    def _output(self, context, output) -> None:
        output.SetFromVector(self._limited(context))

    def _update(self, context, discrete_state) -> None:
        started = _flag(discrete_state.get_vector(self._applied).value())
        if not started and context.get_time() < 0.5 * self._period:
            return  # no period has ended yet (unless primed)
        discrete_state.get_mutable_vector(self._applied).SetFromVector(
            np.append(self._limited(context), 1.0))


def _flag(state) -> bool:
    """The 0/1 flag a drive keeps as its state's last entry (the line filled, the limiter
    started), read against 0.5: a linearization perturbs every state entry (:mod:`drake_coop
    .analysis`), and a flag must not flip under it nor act as a slope."""
    return bool(state[-1] >= 0.5)
