"""Why a sampled closed loop is unstable: the scenario's fields that make it stable again.

:func:`stability_causes` puts each field where a refused scenario differs from the paper's back
to the paper's value, one at a time, checks the loop again where it was unstable
(:mod:`drake_coop.stability.holds`) and names the fields that make it stable; for a controller
tuned at the start it also checks the end of the motion with the tuning made there.
"""

import copy

from pydrake.common.yaml import yaml_dump

from drake_coop.config.controllers import controller_name, default_config
from drake_coop.config.keys import (
    dotted,
    put,
    scenario_tree,
    show_value,
    tree_differences,
    value_at,
)
from drake_coop.config.plant import is_discrete
from drake_coop.config.scenario import Scenario, load_scenario
from drake_coop.diagrams.controllers import lookup
from drake_coop.diagrams.scenario_diagram import ScenarioDiagram, build_diagram
from drake_coop.errors import ConfigError
from drake_coop.stability.holds import (
    HELD_LOOP_FAILURES,
    UnstableLoop,
    check_end_of_motion_stable,
    commanded_pose,
    end_of_motion_pose,
    held_radius,
    rebuilt_end_of_motion_radius,
    rest_radius,
)

#: How many fields :func:`stability_causes` tries, at most (each costs a build and a check).
MAX_CAUSE_CANDIDATES = 12



def stability_causes(built: ScenarioDiagram, unstable: UnstableLoop) -> str:
    """Why the loop of ``built`` is unstable where ``unstable`` says, in words.

    Each field in which the scenario differs from the paper's (with the same controller's
    defaults) is put back to the paper's value on its own, and the loop checked again at the same
    instant; the fields whose paper value makes it stable are the cause. For a controller tuned
    at the start (the cascade's eq. (22)) the end of the motion is also checked with the
    impedance re-tuned there. Costs a build and a check per field tried (only on refusal).
    """
    scenario = built.scenario
    paper = Scenario()
    paper.controller = default_config(controller_name(scenario.controller))
    ours, theirs = (scenario_tree(s) for s in (scenario, paper))
    tried = []
    for path in tree_differences(ours, theirs)[:MAX_CAUSE_CANDIDATES]:
        variant = copy.deepcopy(ours)
        put(variant, path, value_at(theirs, path))
        try:
            radius = _radius_at(load_scenario(yaml_dump(variant)), unstable)
        except (ConfigError, *HELD_LOOP_FAILURES):
            continue  # that field alone cannot go back (e.g. the grasp would be out of reach)
        tried.append((radius, dotted(path), value_at(ours, path), value_at(theirs, path)))
    tried.sort(key=lambda entry: entry[0])
    causes = [entry for entry in tried if entry[0] < 1.0]
    retuned = None
    tuned = lookup(scenario.controller).tuning is not None
    if unstable.instant == "end of motion" and tuned:
        try:
            retuned = rebuilt_end_of_motion_radius(built, end_of_motion_pose(built),
                                                    retune=True)
        except (ConfigError, *HELD_LOOP_FAILURES):
            retuned = None  # re-tuned there, it cannot be checked either: nothing to add
    if causes:
        named = "; ".join(f"{path} = {show_value(value)} (with {_whose(path)} "
                          f"{show_value(default)}: rho = {radius:.4f})"
                          for radius, path, value, default in causes)
        text = f"cause: {named}"
    elif tried:
        text = ("no single field put back to the paper's value makes it stable: " + "; ".join(
            f"{path} = {show_value(value)} -> {show_value(default)} gives rho = {radius:.4f}"
            for radius, path, value, default in tried[:4]))
    else:
        text = ("the paper's scenario with this controller is itself unstable here; a softer or "
                "better damped grasp, a faster controller or other gains are needed")
    if retuned is not None and retuned < 1.0:
        text += (f"; the internal impedance tuned at the start (eq. (22)) no longer fits the "
                 f"arms there: re-tuned at that pose, rho = {retuned:.4f}")
    if any(path == "plant.environment.friction" for _, path, _, _ in causes) \
            and not is_discrete(scenario.plant):
        text += ("; friction needs the discrete cell, which steps contact implicitly "
                 "(plant.formulation: {time_step: 0.001, discrete_contact_approximation: sap})")
    return text



def _whose(path: str) -> str:
    """Whose value a field was put back to: the paper's, or, for a field of the plant's
    formulation the paper's continuous cell does not use (all but ``time_step``), Drake's
    default."""
    if path.startswith("plant.formulation.") and path != "plant.formulation.time_step":
        return "Drake's default"
    return "the paper's"


def _radius_at(scenario: Scenario, unstable: UnstableLoop) -> float:
    built = build_diagram(scenario)
    period = built.controller.period
    if unstable.instant == "initial hold":
        return rest_radius(built)
    if unstable.instant == "path":
        return held_radius(built, commanded_pose(built, unstable.time), unstable.time)
    try:
        return check_end_of_motion_stable(built, period)
    except UnstableLoop as unstable:
        return unstable.radius
