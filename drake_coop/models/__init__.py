"""The model files of the cooperative cell, shipped as package data (``package://drake_coop/...``).

* ``arm.sdf`` — the human-sized 6-DOF arm (its header documents dimensions, masses, limits);
* ``ball.sdf.in`` — the rigid ball, a template filled from
:class:`drake_coop.config.plant.BallConfig`;
* ``surface.sdf`` — the environment surface, welded at its configured height.

An arm is data: :data:`ARM_DESCRIPTIONS` maps the name a scenario gives in ``plant.arms[i].model``
to an :class:`ArmDescription` (its model file, the frame welded to the world at the arm's base
pose, the flange frame its F/T sensor sits on, its number of joints). A new arm is a model file
Drake parses and one row of that table; :func:`drake_coop.robots.descriptions.add_arm` parses it.

Everything loads offline through Drake's :class:`~pydrake.multibody.parsing.Parser` and its
:class:`~pydrake.multibody.parsing.PackageMap`.
"""

import dataclasses as dc
from importlib import resources
from string import Template

from pydrake.multibody.parsing import Parser

ARM_URL = "package://drake_coop/arm.sdf"
SURFACE_URL = "package://drake_coop/surface.sdf"

#: Name of the arm's end-effector frame: the F/T sensor face where the hand holds the object.
TOOL_FRAME = "tool"
#: Name of the arm's base link, welded to the world by the builders.
BASE_LINK = "base"
#: Name of the ball's body and frame (the paper's object frame T_o, at the ball's centre).
BALL_BODY = "ball"
#: Name of the surface's body; its frame's z = 0 plane is the contact plane.
SURFACE_BODY = "surface"


@dc.dataclass(frozen=True)
class ArmDescription:
    """One arm's model: its file, its frames' names and its number of joints."""

    url: str          #: the model file, ``package://...`` (resolved by :func:`make_parser`)
    base_frame: str   #: the frame welded to the world at the arm's base pose
    tool_frame: str   #: the flange's frame T_i: the F/T sensor's face, where the hand holds
    joints: int       #: the arm's actuated revolute joints, base to flange


#: Every arm the cell can be built with, by the name ``plant.arms[i].model`` gives it
#: (a test parses each and checks its frames and its number of joints).
ARM_DESCRIPTIONS: dict[str, ArmDescription] = {
    "drake_coop_arm": ArmDescription(ARM_URL, BASE_LINK, TOOL_FRAME, joints=6),
}
#: The paper's human-sized six-joint arm (``arm.sdf``; its header gives its dimensions).
DEFAULT_ARM = "drake_coop_arm"


def _models_dir():
    return resources.files(__name__)


def make_parser(plant, scope: str | None = None) -> Parser:
    """A Parser for ``plant`` that resolves ``package://drake_coop``; models get ``scope::``."""
    parser = Parser(plant, scope) if scope else Parser(plant)
    parser.package_map().AddPackageXml(str(_models_dir() / "package.xml"))
    return parser


def ball_sdf(radius: float, mass: float) -> str:
    """The SDF text of a solid ball of ``radius`` (m) and ``mass`` (kg)."""
    template = Template((_models_dir() / "ball.sdf.in").read_text())
    inertia = 0.4 * mass * radius**2
    return template.substitute(radius=repr(radius), mass=repr(mass), inertia=repr(inertia))
