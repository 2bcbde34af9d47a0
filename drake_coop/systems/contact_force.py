"""Reads the ball–environment contact force out of the plant's contact results."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import BasicVector, LeafSystem


class ContactForceSensor(LeafSystem):
    """The total point-contact force the ball exerts on the environment, from ContactResults.

    .. pydrake_system::

        name: ContactForceSensor
        input_ports:
        - contact_results
        output_ports:
        - contact_force

    ``contact_force`` (3, world): the force the ball exerts on everything it touches, the
    paper's h_ext (points into the surface). Evaluated only when something reads it (a logger).
    """

    def __init__(self, ball_index: BodyIndex):
        super().__init__()
        self._ball = ball_index
        self._results = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        self.DeclareVectorOutputPort("contact_force", BasicVector(3), self._calc)

    def _calc(self, context, output):
        results = self._results.Eval(context)
        force = np.zeros(3)
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            # contact_force() acts on body B; the ball exerts its negative when it is body B.
            if info.bodyA_index() == self._ball:
                force += info.contact_force()
            elif info.bodyB_index() == self._ball:
                force -= info.contact_force()
        output.SetFromVector(force)
