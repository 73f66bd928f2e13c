"""Controllers for the HER co-simulation: DRTC and TVC behind one protocol (``base``)."""

from controllers.base import Command, Controller, ControllerBase, DesiredSpeed
from controllers.drtc import DRTC
from controllers.params import RobotModel
from controllers.tvc import TVC

__all__ = ["DRTC", "TVC", "Command", "Controller", "ControllerBase", "DesiredSpeed", "RobotModel"]
