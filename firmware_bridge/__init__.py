"""Everything that talks to a robot base's firmware (CAN, MAVLink, simulator).

``open_base(spec)`` opens a base from one string (see :mod:`firmware_bridge.spec`).
"""

from .base import Base, BaseError, Command, Odometry, RecordBase, sanitize_command
from .kinematics import DriveConfig
from .spec import SpecError, open_base, parse_spec

__all__ = ["Base", "BaseError", "Command", "DriveConfig", "Odometry", "RecordBase",
           "SpecError", "open_base", "parse_spec", "sanitize_command"]
