"""The model files of the cooperative cell, shipped as package data (``package://drake_coop/...``).

* ``arm.sdf`` — the human-sized 6-DOF arm (its header documents dimensions, masses, limits);
* ``ball.sdf.in`` — the rigid ball, a template filled from
:class:`drake_coop.config.plant.BallConfig`;
* ``surface.sdf`` — the environment surface, welded at its configured height.

An arm is data: :data:`ARM_DESCRIPTIONS` maps the name a scenario gives in ``plant.arms[i].model``
to an :class:`ArmDescription` (its model file, the frame welded to the world at the arm's base
pose, its joints, and either its own tool frame or the flange a hand is mounted on). A new arm is
a model file Drake parses and one row of that table (or, from a scenario file, one entry of
``plant.arm_models``); :func:`drake_coop.robots.descriptions.add_arm` parses it.

The real robots come from the ``example-robot-data`` package (BSD-3, maintained by the
Pinocchio/Crocoddyl community, on PyPI with its meshes): the Franka Emika Panda (7 joints) and
the Universal Robots UR5 (6 joints). Their URDFs are read as the package ships them; the cell
keeps each one's chain from base to flange (the gripper, the collision meshes and the
transmissions are left out: the cell mounts its own F/T sensor and hand on the flange,
:class:`HandMount`, and its arms never collide).

Everything loads offline through Drake's :class:`~pydrake.multibody.parsing.Parser` and its
:class:`~pydrake.multibody.parsing.PackageMap`.
"""

import dataclasses as dc
import functools
import importlib.metadata
from importlib import resources
from pathlib import Path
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
class HandMount:
    """The 6-axis force/torque sensor and the short rigid hand mounted on an arm's flange.

    Both are solid cylinders on the flange's z axis: the sensor (``sensor_length`` m long,
    ``sensor_mass`` kg), then the hand (``hand_length`` m, ``hand_mass`` kg), whose far end is
    the tool frame T_i (the grasp point, x axis along the flange's z axis: out of the hand).
    """

    sensor_mass: float = 0.3
    sensor_length: float = 0.035
    hand_mass: float = 0.4
    hand_length: float = 0.1
    radius: float = 0.04

    @property
    def reach(self) -> float:
        """The tool frame's distance from the flange (m)."""
        return self.sensor_length + self.hand_length


@dc.dataclass(frozen=True)
class ArmDescription:
    """One arm's model: its file, its frames' names and its joints.

    An arm either has its own hand (``flange_frame`` empty: ``tool_frame`` is in its model file)
    or a hand mounted on ``flange_frame`` (a :class:`HandMount`, which adds the frame
    ``tool_frame``). A URDF arm is read as its chain from ``base_frame`` to ``flange_frame``
    (:func:`drake_coop.robots.descriptions.add_arm`).
    """

    url: str          #: the model file: ``package://...`` (see :func:`make_parser`) or a path
    base_frame: str   #: the frame welded to the world at the arm's base pose
    joints: tuple[str, ...]  #: the arm's actuated revolute joints, base to flange
    tool_frame: str = TOOL_FRAME  #: T_i: where the hand holds the object (the sensor's origin)
    flange_frame: str = ""  #: the flange a hand is mounted on ("": the model has its hand)
    home_deg: tuple[float, ...] = ()  #: a posture seeding the inverse kinematics (deg)
    #: (package name, folder) pairs the model's ``package://`` URLs need beyond the built-in ones
    packages: tuple[tuple[str, str], ...] = ()

    @property
    def mounts_hand(self) -> bool:
        """Whether the cell mounts a :class:`HandMount` on this arm's flange."""
        return bool(self.flange_frame)


#: The ``example-robot-data`` package's models, by the package name their URDFs use.
ROBOT_DATA = "example-robot-data"
_PANDA_URL = f"package://{ROBOT_DATA}/robots/panda_description/urdf/panda.urdf"
_UR5_URL = f"package://{ROBOT_DATA}/robots/ur_description/urdf/ur5_robot.urdf"

#: Every arm the cell can be built with, by the name ``plant.arms[i].model`` gives it
#: (a test parses each and checks its frames and its joints).
ARM_DESCRIPTIONS: dict[str, ArmDescription] = {
    "drake_coop_arm": ArmDescription(
        ARM_URL, BASE_LINK, ("shoulder_yaw", "shoulder_pitch", "elbow", "wrist_roll",
                             "wrist_pitch", "wrist_yaw"),
        home_deg=(10.0, 60.0, -90.0, 0.0, 30.0, 60.0)),
    "panda": ArmDescription(
        _PANDA_URL, "panda_link0", tuple(f"panda_joint{k}" for k in range(1, 8)),
        flange_frame="panda_link8", home_deg=(0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0)),
    "ur5": ArmDescription(
        _UR5_URL, "base_link", ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"),
        flange_frame="tool0", home_deg=(0.0, -90.0, 90.0, -90.0, -90.0, 0.0)),
}
#: The paper's human-sized six-joint arm (``arm.sdf``; its header gives its dimensions).
DEFAULT_ARM = "drake_coop_arm"


def _models_dir():
    return resources.files(__name__)


@functools.cache
def robot_data_path() -> Path | None:
    """Where the installed ``example-robot-data`` package keeps its robots (None if missing)."""
    try:
        distribution = importlib.metadata.distribution(ROBOT_DATA)
    except importlib.metadata.PackageNotFoundError:
        return None
    path = Path(distribution.locate_file(f"cmeel.prefix/share/{ROBOT_DATA}"))
    return path if path.is_dir() else None


def make_parser(plant, scope: str | None = None,
                packages: tuple[tuple[str, str], ...] = ()) -> Parser:
    """A Parser for ``plant`` that resolves ``package://drake_coop``, ``package://example-robot-
    data`` and each (name, folder) of ``packages``; models get ``scope::``."""
    parser = Parser(plant, scope) if scope else Parser(plant)
    package_map = parser.package_map()
    package_map.AddPackageXml(str(_models_dir() / "package.xml"))
    robot_data = robot_data_path()
    if robot_data is not None and not package_map.Contains(ROBOT_DATA):
        package_map.Add(ROBOT_DATA, str(robot_data))
    for name, folder in packages:
        if not package_map.Contains(name):
            package_map.Add(name, folder)
    return parser


def ball_sdf(radius: float, mass: float) -> str:
    """The SDF text of a solid ball of ``radius`` (m) and ``mass`` (kg)."""
    template = Template((_models_dir() / "ball.sdf.in").read_text())
    inertia = 0.4 * mass * radius**2
    return template.substitute(radius=repr(radius), mass=repr(mass), inertia=repr(inertia))
