"""The model files of the cooperative cell, shipped as package data (``package://drake_coop/...``).

* ``arm.sdf`` — the human-sized 6-DOF arm (its header documents dimensions, masses, limits);
* ``ball.sdf.in`` — the rigid ball, a template filled from
:class:`drake_coop.config.plant.BallConfig`;
* ``surface.sdf`` — the environment surface, welded at its configured height.

Everything loads offline through Drake's :class:`~pydrake.multibody.parsing.Parser` and its
:class:`~pydrake.multibody.parsing.PackageMap`.
"""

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
