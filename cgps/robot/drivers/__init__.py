"""Drivers for real robots: the Khepera's serial protocol and a gymnasium environment over it."""

from .khepera import (BAUD_RATES, Khepera, ProtocolError, RobotError, RobotNotAnswering, RobotReset,
                      open_line)
from .env import KheperaRobotEnv, make_robot_env

__all__ = ["BAUD_RATES", "Khepera", "KheperaRobotEnv", "ProtocolError", "RobotError", "RobotNotAnswering",
           "RobotReset", "make_robot_env", "open_line"]
