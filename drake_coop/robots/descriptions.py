"""Parsing an arm of :data:`drake_coop.models.ARM_DESCRIPTIONS` into a plant.

Everything that parses an arm — the cell's plant (:mod:`drake_coop.diagrams.cell`), each
controller's own model of it (:class:`~drake_coop.robots.arm_model.ArmModel`), the tests'
single-arm plants — goes through :func:`add_arm`.

An SDF arm is parsed as its file is. A URDF arm is parsed as its chain: the links from the base
frame to the flange and the joints between them, without collision geometry (the cell's arms
never collide, and Drake refuses the ``.stl`` collision meshes many URDFs ship), without the
gripper beyond the flange, without ``<gazebo>`` elements, and with one simple transmission per
joint of the description (Drake makes it an actuator with the joint's effort limit). Mesh
files named relative to the URDF are made absolute. On a flange, :func:`add_arm` mounts the
hand of a :class:`~drake_coop.models.HandMount`: one rigid body (sensor and hand) welded there
and the tool frame at its end.
"""

import os
import xml.etree.ElementTree as ElementTree

import numpy as np
from pydrake.geometry import Cylinder
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    ModelInstanceIndex,
    RevoluteJoint,
    SpatialInertia,
    UnitInertia,
)

from drake_coop import models
from drake_coop.models import ArmDescription, HandMount


class ArmDescriptionError(ValueError):
    """An arm's model file does not hold the chain its description names."""


def add_arm(plant: MultibodyPlant, description: ArmDescription, X_WB: RigidTransform,
            scope: str | None = None, hand: HandMount | None = None) -> ModelInstanceIndex:
    """Parse ``description``'s model into ``plant`` (its names under ``scope::``, if given), weld
    its base frame to the world at X_WB and, if it has a flange, mount ``hand`` there (the
    default :class:`~drake_coop.models.HandMount` if None); its model instance.

    Raises :class:`ArmDescriptionError` naming the frame or joint the file lacks."""
    parser = models.make_parser(plant, scope, description.packages)
    if description.url.lower().endswith(".urdf"):
        path = parser.package_map().ResolveUrl(description.url) if "://" in description.url \
            else description.url
        text = urdf_chain(path, description)
        (instance,) = parser.AddModelsFromString(text, "urdf")
    else:
        (instance,) = parser.AddModels(url=description.url) if "://" in description.url \
            else parser.AddModels(description.url)
    for frame in (description.base_frame, description.flange_frame or description.tool_frame):
        if not plant.HasFrameNamed(frame, instance):
            raise ArmDescriptionError(f"{description.url}: has no frame {frame!r}")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(description.base_frame, instance),
                     X_WB)
    for name in description.joints:
        if not plant.HasJointNamed(name, instance):
            raise ArmDescriptionError(f"{description.url}: has no joint {name!r}")
        joint = plant.GetJointByName(name, instance)
        if not isinstance(joint, RevoluteJoint):
            raise ArmDescriptionError(f"{description.url}: joint {name!r} is not revolute")
        # (GetJointActuatorIndices(instance) is empty before Finalize: look at all of them.)
        if not any(plant.get_joint_actuator(index).joint().index() == joint.index()
                   for index in plant.GetJointActuatorIndices()):
            raise ArmDescriptionError(f"{description.url}: joint {name!r} has no actuator "
                                      f"(an SDF joint needs an <effort> limit)")
    if description.mounts_hand:
        mount_hand(plant, instance, plant.GetFrameByName(description.flange_frame, instance),
                   HandMount() if hand is None else hand, description.tool_frame)
    return instance


def mount_hand(plant: MultibodyPlant, instance: ModelInstanceIndex, flange, hand: HandMount,
               tool_frame: str) -> None:
    """Weld the sensor and hand of ``hand`` to ``flange`` as one rigid body and add the tool
    frame ``tool_frame`` at its end (x along the flange's z axis, z along the flange's x)."""
    mass = hand.sensor_mass + hand.hand_mass
    # Each part a solid cylinder on the flange's z axis; their centre of mass and inertia.
    centres = np.array([hand.sensor_length / 2, hand.sensor_length + hand.hand_length / 2])
    masses = np.array([hand.sensor_mass, hand.hand_mass])
    lengths = np.array([hand.sensor_length, hand.hand_length])
    com = float(masses @ centres / mass)
    about_axis = 0.5 * mass * hand.radius**2
    across = float(sum(m * (3 * hand.radius**2 + length**2) / 12 + m * (c - com)**2
                       for m, length, c in zip(masses, lengths, centres, strict=True)))
    inertia = SpatialInertia(mass, [0.0, 0.0, com],
                             _unit_inertia(mass, com, across, about_axis))
    body = plant.AddRigidBody("hand", instance, inertia)
    plant.WeldFrames(flange, body.body_frame(), RigidTransform())
    plant.AddFrame(FixedOffsetFrame(
        tool_frame, body.body_frame(),
        RigidTransform(RotationMatrix.MakeYRotation(-np.pi / 2), [0.0, 0.0, hand.reach])))
    if plant.geometry_source_is_registered():
        for name, length, offset, color in (
                ("sensor", hand.sensor_length, 0.0, [0.25, 0.25, 0.28, 1.0]),
                ("hand", hand.hand_length, hand.sensor_length, [0.75, 0.75, 0.78, 1.0])):
            radius = hand.radius if name == "sensor" else 0.6 * hand.radius
            plant.RegisterVisualGeometry(
                body, RigidTransform([0.0, 0.0, offset + length / 2]), Cylinder(radius, length),
                name, np.array(color))


def _unit_inertia(mass: float, com: float, across: float, about_axis: float) -> UnitInertia:
    """The unit inertia about the body origin of a body of ``mass`` whose centre of mass is
    ``com`` along z and whose inertia about it is diag(across, across, about_axis)."""
    shift = mass * com**2
    return UnitInertia((across + shift) / mass, (across + shift) / mass, about_axis / mass)


def urdf_chain(path: str, description: ArmDescription) -> str:
    """The URDF text of the chain from ``description.base_frame`` to its flange in the file at
    ``path``: see the module docstring."""
    tree = ElementTree.parse(path)
    robot = tree.getroot()
    end = description.flange_frame or description.tool_frame
    joints = {joint.find("child").get("link"): joint for joint in robot.findall("joint")}
    chain, link = [end], end
    while link != description.base_frame:
        if link not in joints:
            raise ArmDescriptionError(f"{description.url}: no chain of joints from link "
                                      f"{description.base_frame!r} to link {end!r}")
        link = joints[link].find("parent").get("link")
        chain.append(link)
    keep = set(chain)
    folder = os.path.dirname(os.path.abspath(path))
    for element in list(robot):
        if element.tag == "link" and element.get("name") in keep:
            for collision in element.findall("collision"):
                element.remove(collision)
            for mesh in element.iter("mesh"):
                filename = mesh.get("filename", "")
                if "://" not in filename and not os.path.isabs(filename):
                    mesh.set("filename", os.path.join(folder, filename))
        elif (element.tag == "joint" and element.find("child").get("link") in keep
              and element.find("parent").get("link") in keep):
            for unsupported in element.findall("safety_controller"):
                element.remove(unsupported)
        elif element.tag not in ("material",):
            robot.remove(element)
    for name in description.joints:
        transmission = ElementTree.SubElement(robot, "transmission", name=f"{name}_transmission")
        ElementTree.SubElement(transmission, "type").text = \
            "transmission_interface/SimpleTransmission"
        ElementTree.SubElement(ElementTree.SubElement(transmission, "joint", name=name),
                               "hardwareInterface").text = \
            "hardware_interface/EffortJointInterface"
        ElementTree.SubElement(ElementTree.SubElement(transmission, "actuator", name=name),
                               "mechanicalReduction").text = "1"
    return ElementTree.tostring(robot, encoding="unicode")
