"""A ROS 2-style peer for the tests, run in its own process (``python -m
tests.firmware_bridge.ros2_peer MODE ...``) with the loopback DDS config:

- ``listen``: a ``/cmd_vel`` subscription (reliable, like an rclcpp default
  subscriber); writes one JSON line per Twist (receive time, linear.x,
  angular.z, and the sample's CDR bytes in hex) to ``--out``;
- ``robot``: a minimal ROS 2 robot: integrates the Twists it hears (unicycle)
  and publishes ``nav_msgs/Odometry`` on ``--odom`` at ``--rate`` Hz;
- ``camera``: publishes the images of ``--folder`` as ``sensor_msgs/Image``
  (mono8 or bgr8) or ``CompressedImage`` (png) on ``--topic`` at ``--rate`` Hz.

Every mode exits after ``--seconds`` s (``robot`` with ``--after-first-twist S``: S s
after the first Twist it hears, so a slow start-up of the run under test on a loaded
machine does not eat its driving time); ``--ready FILE`` is created once its DDS
entities exist.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from firmware_bridge import ros2
from firmware_bridge import ros2_msgs as m


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("mode", choices=("listen", "robot", "camera"))
    p.add_argument("--domain", type=int, default=0)
    p.add_argument("--topic", default="/cmd_vel")
    p.add_argument("--odom", default="/odom")
    p.add_argument("--out", type=Path)
    p.add_argument("--folder", type=Path)
    p.add_argument("--type", default="image", choices=("image", "compressed"))
    p.add_argument("--rate", type=float, default=30.0)
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--ready", type=Path)
    p.add_argument("--after-first-twist", type=float, default=None)
    a = p.parse_args(argv)
    end = time.monotonic() + a.seconds
    if a.mode == "listen":
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        dp = ros2.participant(a.domain)
        rd = DataReader(dp, Topic(dp, ros2.dds_topic(a.topic), m.Twist), qos=ros2.qos("command"))
        if a.ready:
            a.ready.write_text("ready\n")
        with open(a.out, "w", buffering=1) as out:
            while time.monotonic() < end:
                for s in rd.take(N=64):
                    if not isinstance(s, m.Twist):
                        continue  # an invalid sample: the writer went away
                    out.write(json.dumps({"t": time.time(), "v": s.linear.x, "omega": s.angular.z,
                                          "cdr": s.serialize(use_version_2=False).hex()}) + "\n")
                time.sleep(0.005)
    elif a.mode == "robot":
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        dp = ros2.participant(a.domain)
        rd = DataReader(dp, Topic(dp, ros2.dds_topic(a.topic), m.Twist), qos=ros2.qos("command"))
        wr = ros2.writer(a.domain, a.odom, m.Odometry, "sensor")
        if a.ready:
            a.ready.write_text("ready\n")
        x = y = th = v = w = 0.0
        last = time.monotonic()
        heard = 0
        while time.monotonic() < end:
            for s in rd.take(N=64):
                if isinstance(s, m.Twist):
                    v, w = s.linear.x, s.angular.z
                    heard += 1
                    if heard == 1 and a.after_first_twist is not None:
                        end = min(end, time.monotonic() + a.after_first_twist)
            now = time.monotonic()
            dt, last = now - last, now
            mid = th + 0.5 * w * dt
            x, y, th = x + v * math.cos(mid) * dt, y + v * math.sin(mid) * dt, th + w * dt
            wr.write(m.odometry_msg(time.time(), x, y, th, v, w))
            time.sleep(1.0 / a.rate)
        if a.out:
            a.out.write_text(json.dumps({"x": x, "y": y, "theta": th, "twists": heard,
                                         "last": [v, w]}) + "\n")
    else:
        import cv2

        from lowres_nav.sources import list_images

        frames = [cv2.imread(str(f), cv2.IMREAD_UNCHANGED) for f in list_images(a.folder)]
        msg_type = m.Image if a.type == "image" else m.CompressedImage
        wr = ros2.writer(a.domain, a.topic, msg_type, "sensor")
        if a.ready:
            a.ready.write_text("ready\n")
        i = 0
        while time.monotonic() < end:
            img = frames[i % len(frames)]
            head = m.Header(m.time_msg(time.time()), "camera")
            if a.type == "image":
                enc = "mono8" if img.ndim == 2 else "bgr8"
                wr.write(m.Image(head, img.shape[0], img.shape[1], enc, 0,
                                 img.shape[1] * (1 if img.ndim == 2 else 3), img.tobytes()))
            else:
                wr.write(m.CompressedImage(head, "png", cv2.imencode(".png", img)[1].tobytes()))
            i += 1
            time.sleep(1.0 / a.rate)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
