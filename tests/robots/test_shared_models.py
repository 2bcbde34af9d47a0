"""Arm models are parsed once per thread and shared by the cells built there."""

import threading

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from drake_coop.config.plant import PlantConfig
from drake_coop.diagrams.cell import add_cell
from drake_coop.robots.arm_model import shared_arm_model


def test_the_same_arguments_give_the_same_model_and_others_another():
    X_WB = RigidTransform([0.0, 0.3, 0.0])
    model = shared_arm_model(X_WB, 9.81)
    assert shared_arm_model(RigidTransform([0.0, 0.3, 0.0]), 9.81) is model
    assert shared_arm_model(X_WB, 20.0) is not model
    assert shared_arm_model(X_WB, 9.81, link_mass_scale=1.1) is not model
    assert shared_arm_model(X_WB, 9.81, torque_limits=[50.0] * 6) is not model
    heavy = shared_arm_model(X_WB, 9.81, link_mass_scale=1.1)
    q = np.full(6, 0.3)
    model.set_state(q)
    heavy.set_state(q)
    assert not np.allclose(model.mass_matrix(), heavy.mass_matrix())


def test_cells_of_one_thread_share_their_arm_models_and_threads_do_not():
    first, second = (add_cell(DiagramBuilder(), PlantConfig()) for _ in range(2))
    assert all(a.model is b.model for a, b in zip(first.arms, second.arms, strict=True))
    other = []
    thread = threading.Thread(target=lambda: other.append(add_cell(DiagramBuilder(),
                                                                   PlantConfig())))
    thread.start()
    thread.join()
    assert all(a.model is not b.model for a, b in zip(first.arms, other[0].arms, strict=True))
