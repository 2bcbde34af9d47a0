"""A controller's periodic tick, and where it falls against a discrete plant's step.

Drake's ``Simulator`` applies, at one time, every unrestricted update before any discrete update,
and every discrete update from the same context (simultaneously). A torque a controller holds in
discrete state is then what a discrete ``MultibodyPlant`` stepping at the same tick reads *before*
the controller's update: the plant's step at t_k applies τ_{k−1}, a delay of one control period
the continuous cell (which integrates from t_k with τ_k) does not have. Declared as an unrestricted
update, the tick lands before the plant's step: the step from x_k applies τ_k = τ(x_k), the
zero-order hold of the continuous cell. Only the systems whose output the actuation reads (the
torque's holders) need that; every other stage keeps its discrete update. The plant must step
as a discrete update for this: with sampled output ports (``use_sampled_output_ports``) Drake
steps it as an unrestricted update too, together with the ticks, and the delay is back
(``tests/systems/test_ticks.py``), which is why the discrete cell refuses them.
"""

from collections.abc import Callable

from pydrake.systems.framework import LeafSystem


def declare_periodic_tick(system: LeafSystem, period: float,
                          update: Callable, before_plant_step: bool) -> None:
    """Declare ``update(context, discrete_state)`` as ``system``'s tick every ``period`` s from
    t = 0: a periodic discrete update, or with ``before_plant_step`` an unrestricted one that
    writes the same discrete state before a discrete plant's step at the same time (module
    docstring). On a continuous plant the two give the same run."""
    if not before_plant_step:
        system.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, update)
        return

    def unrestricted(context, state):
        return update(context, state.get_mutable_discrete_state())

    system.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, unrestricted)
