"""``SimBase``: the simulated robot behind the same interface a real base has.

The navigator side only sees :class:`firmware_bridge.base.Base`: ``send(v,
omega)`` (sanitised and clamped there), ``stop()``, ``odometry()`` (the
drifting wheel odometry, never the truth), ``healthy()``, ``close()``. The
simulation side (the sim runner) advances the physics on a simulated clock
with :meth:`SimBase.advance` and reads the ground truth from
``base.robot.true_pose``. Nothing here sleeps or looks at the wall clock.
"""

from __future__ import annotations

from firmware_bridge.base import Base, BaseError, Odometry
from firmware_bridge.kinematics import DriveConfig

from .robot import DiffDriveRobot


class SimBase(Base):
    """A :class:`Base` driving a :class:`~.robot.DiffDriveRobot` (scheme ``sim``).

    ``odometry().t`` is the simulated time in seconds since the start;
    ``x``, ``y``, ``theta`` are the odometry pose in metres/radians in a frame
    that coincides with the world frame at the start.
    """

    scheme = "sim"

    def __init__(self, robot: DiffDriveRobot, drive: DriveConfig | None = None) -> None:
        super().__init__(drive if drive is not None else robot.drive)
        self.robot = robot

    @property
    def time(self) -> float:
        """Simulated clock, s."""
        return self.robot.t

    def advance(self, dt: float) -> None:
        """Step the physics by ``dt`` simulated seconds."""
        if self.closed:
            raise BaseError("sim base is closed")
        with self._lock:
            self.robot.step(dt)

    def _send_raw(self, v: float, omega: float) -> None:
        self.robot.command(v, omega)

    def odometry(self) -> Odometry:
        with self._lock:
            p = self.robot.odom_pose
            vl, vr = self.robot.measured_wheel_speeds
            return Odometry(self.robot.t, p.x, p.y, p.theta, vl, vr)

    def healthy(self) -> bool:
        return not self.closed and not self.robot.collided
