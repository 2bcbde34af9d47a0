"""Drake LeafSystems of drake_coop: sensors and controller stages, one system per concept."""

from drake_coop.systems.commanded_task import CommandedTask
from drake_coop.systems.external_impedance import EnvironmentModel, ExternalImpedance
from drake_coop.systems.gravity_compensation import GravityCompensation
from drake_coop.systems.hybrid_force_position import HybridForcePosition
from drake_coop.systems.impedance_stage import ImpedanceStage
from drake_coop.systems.internal_impedance import InternalImpedance
from drake_coop.systems.internal_wrench_estimator import InternalWrenchEstimator
from drake_coop.systems.motion_controller import MotionController
from drake_coop.systems.object_impedance import ObjectImpedanceController
from drake_coop.systems.object_kinematics import ObjectToEndEffectors
from drake_coop.systems.wrench_sensor import ForceTorqueSensors

__all__ = [
    "CommandedTask",
    "EnvironmentModel",
    "ExternalImpedance",
    "ForceTorqueSensors",
    "GravityCompensation",
    "HybridForcePosition",
    "ImpedanceStage",
    "InternalImpedance",
    "InternalWrenchEstimator",
    "MotionController",
    "ObjectImpedanceController",
    "ObjectToEndEffectors",
]
