"""An arm's links stay clear of the surface and of the ball: a cell whose arms would pass through
either is refused naming the arm, the point and the distance (the arms have no collision geometry
in the cell, so it would run)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform

from drake_coop.config.plant import PlantConfig, world_pose
from drake_coop.config.scenario import Scenario
from drake_coop.robots.arm_model import ArmModel
from drake_coop.robots.initial_conditions import UnreachableGraspError, require_clear
from drake_coop.run import prepare_run


def test_bases_below_the_surface_are_refused():
    scenario = Scenario()
    for i, y in enumerate((-0.25, 0.25)):  # an IK solution exists, the links under the surface
        scenario.plant.arms[i].base_pose = world_pose([0.0, y, 0.3])
        scenario.plant.arms[i].initial_guess_deg = [(-1) ** i * 10.0, -60.0, 90.0, 0.0, -30.0,
                                                    (-1) ** i * 60.0]
    with pytest.raises(UnreachableGraspError, match=(
            r"^arms\[0\] \('arm1'\): its base is 0\.1 m below the surface "
            r"\(plant\.environment\.height = 0\.4 m\); the arm would pass through it$")):
        prepare_run(scenario, check_path=False)


def test_a_link_through_the_ball_is_refused_and_the_paper_arms_are_clear():
    config = PlantConfig()
    arm = ArmModel(RigidTransform([0.0, -0.25, 0.8]))
    q = np.radians(config.arms[0].initial_guess_deg)
    arm.set_state(q)
    points = dict(arm.chain_points())
    require_clear(arm, q, config, RigidTransform([0.35, 0.0, 0.55]), "arm1")  # far from it
    names = list(points)
    middle = 0.5 * (points[names[2]] + points[names[3]])  # on the link to the third joint
    with pytest.raises(UnreachableGraspError,
                       match=rf"^arm1: its link to the {names[3]} passes 0\.1 m inside the ball"):
        require_clear(arm, q, config, RigidTransform(middle), "arm1")
