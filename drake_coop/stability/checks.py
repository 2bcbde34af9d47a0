"""The checks a scenario's built loop passes before it runs, and the refusal when it fails one.

:func:`check_before_run` holds the sampled closed loop at the start, at poses along the commanded
path and at its end (:mod:`drake_coop.stability.holds`); a loop that is unstable at one of them is
refused naming the scenario's fields that make it stable again
(:mod:`drake_coop.stability.causes`), and a held loop that cannot even be evaluated (a stage's
named error, a non-finite linearization) is refused naming the failure.
"""

import time

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from drake_coop.config.controllers import controller_name
from drake_coop.diagrams.scenario_diagram import ScenarioDiagram
from drake_coop.errors import ConfigError
from drake_coop.stability.causes import stability_causes
from drake_coop.stability.holds import (
    HELD_LOOP_FAILURES,
    UnstableLoop,
    check_closed_loop_stable,
    check_end_of_motion_stable,
    check_path_stable,
    radius_memo,
)


def check_before_run(built: ScenarioDiagram, simulator_config: SimulatorConfig,
                     check_path: bool = True, timings: list | None = None
                     ) -> tuple[float, list, float | None]:
    """(ρ at the initial hold, [(t, ρ)] held along the commanded path, ρ held at its end) of
    ``built``'s sampled loop, integrated as ``simulator_config`` says; without ``check_path``
    only the first (the others ``[]`` and None). Each radius is served by the diagram's
    :func:`~drake_coop.stability.holds.radius_memo` where it holds the same held loop. With
    ``timings`` (a list), one ``{"check", "s", "served", "computed"}`` per check is appended
    to it: its name, its wall time and how many of its radii were served and computed.

    Raises :class:`~drake_coop.errors.ConfigError`: for a loop unstable where it is held, with
    its cause (:func:`~drake_coop.stability.causes.stability_causes`); for a held loop that
    fails, with the failure.
    """
    period = built.controller.period
    timed = _Timed(built, [] if timings is None else timings)
    try:
        radius = timed("initial hold", check_closed_loop_stable, built, period,
                       simulator_config)
        path_radii = timed("path", check_path_stable, built) if check_path else []
        end_radius = (timed("end of motion", check_end_of_motion_stable, built, period)
                      if check_path else None)
    except UnstableLoop as unstable:
        raise ConfigError(f"{unstable}; {stability_causes(built, unstable)}") from unstable
    except (RuntimeError, np.linalg.LinAlgError) as failure:  # HELD_LOOP_FAILURES among them
        if not isinstance(failure, HELD_LOOP_FAILURES) and "non-finite" not in str(failure):
            raise  # a bug, not the design
        # A stage's named error (a non-finite signal, the torque watchdog, the angle/axis
        # limit), Drake's on a non-finite value, or a linearization of non-finite numbers, in a
        # held loop before any simulation: the design cannot run as given (a force or a
        # damping so large that the laws overflow).
        name = controller_name(built.scenario.controller)
        raise ConfigError(f"the sampled closed loop of {name} "
                          f"cannot be checked before the run, a held loop fails: "
                          f"{type(failure).__name__}: {' '.join(str(failure).split())}") \
            from failure
    return radius, path_radii, end_radius


class _Timed:
    """Calls a check and appends to ``timings`` its name, its wall time and how many radii the
    memo served and computed for it (the path check: one entry for all its poses)."""

    def __init__(self, built: ScenarioDiagram, timings: list):
        self.memo = radius_memo(built)
        self.timings = timings

    def __call__(self, name: str, check, *args):
        served, computed = self.memo.served, self.memo.computed
        start = time.perf_counter()
        try:
            return check(*args)
        finally:
            self.timings.append({"check": name, "s": time.perf_counter() - start,
                                 "served": self.memo.served - served,
                                 "computed": self.memo.computed - computed})
