"""Drake LeafSystems of drake_coop: sensors and controller stages, one system per concept."""

from drake_coop.systems.gravity_compensation import GravityCompensation
from drake_coop.systems.wrench_sensor import ForceTorqueSensor

__all__ = ["ForceTorqueSensor", "GravityCompensation"]
