"""The ROS 2 base and messages (firmware_bridge.ros2, ros2_msgs): bytes against the rosbags
CDR serializer, names and specs, and ``lowres-nav run`` against ROS 2-style peers in other
processes, all on the loopback DDS config (tests/conftest.py sets CYCLONEDDS_URI)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="the ROS 2 base needs the [ros2] extra (cyclonedds)")
rosbags_typesys = pytest.importorskip("rosbags.typesys", reason="needs rosbags (the [bags] extra)")

from firmware_bridge import BaseError, SpecError, open_base, parse_spec  # noqa: E402
from firmware_bridge import ros2  # noqa: E402
from firmware_bridge import ros2_msgs as m  # noqa: E402

from .fb_helpers import REPO, wait_for  # noqa: E402

TS = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_HUMBLE)


def _rb(name, **kw):
    return TS.types[name](**kw)


def _rb_header(sec, nanosec, frame_id):
    return _rb("std_msgs/msg/Header", stamp=_rb("builtin_interfaces/msg/Time", sec=sec,
                                                 nanosec=nanosec), frame_id=frame_id)


def _rb_vec(name, x, y, z):
    return _rb(name, x=x, y=y, z=z)


def test_bytes_equal_the_rosbags_cdr_serializer():
    """Our CDR for every message type equals rosbags' (independent) serializer, byte for byte;
    odd-length strings before doubles exercise the XCDR1 8-byte alignment."""
    rb_twist = _rb("geometry_msgs/msg/Twist",
                   linear=_rb_vec("geometry_msgs/msg/Vector3", 0.4, 0.0, 0.0),
                   angular=_rb_vec("geometry_msgs/msg/Vector3", 0.0, 0.0, -0.25))
    th = 0.7
    cov = np.arange(36, dtype=np.float64)
    ours_odom = m.odometry_msg(12.345678901, 1.5, -2.25, th, 0.3, 0.1, "odom", "base")
    ours_odom.pose.covariance = list(cov)
    rb_odom = _rb(
        "nav_msgs/msg/Odometry", header=_rb_header(12, 345678901, "odom"), child_frame_id="base",
        pose=_rb("geometry_msgs/msg/PoseWithCovariance", pose=_rb(
            "geometry_msgs/msg/Pose", position=_rb_vec("geometry_msgs/msg/Point", 1.5, -2.25, 0.0),
            orientation=_rb("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(th / 2),
                            w=math.cos(th / 2))), covariance=cov),
        twist=_rb("geometry_msgs/msg/TwistWithCovariance", twist=_rb(
            "geometry_msgs/msg/Twist", linear=_rb_vec("geometry_msgs/msg/Vector3", 0.3, 0.0, 0.0),
            angular=_rb_vec("geometry_msgs/msg/Vector3", 0.0, 0.0, 0.1)), covariance=np.zeros(36)))
    pixels = np.arange(24 * 33, dtype=np.uint8)
    cases = [
        (m.twist_msg(0.4, -0.25), rb_twist, "geometry_msgs/msg/Twist"),
        (ours_odom, rb_odom, "nav_msgs/msg/Odometry"),
        (m.Image(m.Header(m.Time(3, 7), "cam"), 24, 32, "mono8", 0, 33, pixels.tobytes()),
         _rb("sensor_msgs/msg/Image", header=_rb_header(3, 7, "cam"), height=24, width=32,
             encoding="mono8", is_bigendian=0, step=33, data=pixels), "sensor_msgs/msg/Image"),
        (m.CompressedImage(m.Header(m.Time(1, 2), "c"), "png", b"\x89PNG"),
         _rb("sensor_msgs/msg/CompressedImage", header=_rb_header(1, 2, "c"), format="png",
             data=np.frombuffer(b"\x89PNG", np.uint8)), "sensor_msgs/msg/CompressedImage"),
        (m.String('{"mode": "centering"}'), _rb("std_msgs/msg/String",
                                                data='{"mode": "centering"}'),
         "std_msgs/msg/String"),
    ]
    for ours, theirs, name in cases:
        assert ours.serialize(use_version_2=False) == bytes(TS.serialize_cdr(theirs, name)), name
    # and the writer's QoS really selects that representation (plain CDR, XCDR1)
    assert ros2.qos("command")[m_policy("DataRepresentation")].use_cdrv0_representation


def m_policy(name):
    from cyclonedds.qos import Policy

    return getattr(Policy, name)


def test_yaw_of_quaternions():
    for th in (0.0, 0.5, -2.0, math.pi - 1e-9):
        q = m.yaw_quaternion(th)
        assert m.quaternion_yaw(q.x, q.y, q.z, q.w) == pytest.approx(th)
    # a rotation about x does not change the yaw
    s = math.sin(0.3)
    assert m.quaternion_yaw(s, 0.0, 0.0, math.cos(0.3)) == pytest.approx(0.0)


def test_names_and_spec():
    assert ros2.dds_topic("/cmd_vel") == "rt/cmd_vel"
    assert ros2.dds_topic("/robot1/odom") == "rt/robot1/odom"
    for bad in ("cmd_vel", "/", "/a//b", "/9lives", "/cmd-vel"):
        with pytest.raises(ValueError):
            ros2.dds_topic(bad)
    assert m.Twist.__idl_typename__ == "geometry_msgs::msg::dds_::Twist_"
    p = parse_spec("ros2:/cmd_vel?odom=/odom&domain=7")
    assert (p.scheme, p.target, p.options) == ("ros2", "/cmd_vel",
                                               {"odom": "/odom", "domain": 7, "timeout": 1.0})
    with pytest.raises(SpecError, match="needs ros2:<ROS 2 command topic"):
        parse_spec("ros2")
    with pytest.raises(SpecError, match=r"expected an integer in \[0, 232\]"):
        parse_spec("ros2:/cmd_vel?domain=400")


def test_no_cyclonedds_uri_is_one_line(monkeypatch):
    monkeypatch.delenv("CYCLONEDDS_URI")
    monkeypatch.setattr(ros2, "_participants", {})
    with pytest.raises(BaseError, match="CYCLONEDDS_URI is not set: name the DDS network"):
        open_base("ros2:/cmd_vel?domain=3")


# -- across processes ----------------------------------------------------------------------

def _peer(mode: str, tmp: Path, *args: str) -> subprocess.Popen:
    ready = tmp / f"{mode}.ready"
    proc = subprocess.Popen([sys.executable, "-m", "tests.firmware_bridge.ros2_peer", mode,
                             "--ready", str(ready), *args], cwd=REPO, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert wait_for(lambda: ready.is_file() or proc.poll() is not None, 30), "peer did not start"
    assert proc.poll() is None, proc.communicate()[1]
    return proc


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    assert env["CYCLONEDDS_URI"].endswith("cyclonedds-loopback.xml")
    return env


def _run(tmp: Path, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lowres_nav", "run", "--log", str(tmp / "run"),
                           "--quiet", *args], capture_output=True, text=True, timeout=timeout,
                          env=_env(), cwd=tmp)


def _finish(proc: subprocess.Popen) -> str:
    try:
        return proc.communicate(timeout=30)[1]
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()[1]


def test_run_publishes_twists_a_subscriber_in_another_process_sees(tmp_path, dds_domain):
    """lowres-nav run --camera sim:straight --base ros2:/cmd_vel drives the simulated world."""
    pytest.importorskip("lowres_nav.sim.render")
    out = tmp_path / "twists.jsonl"
    listener = _peer("listen", tmp_path, "--domain", str(dds_domain), "--out", str(out),
                     "--seconds", "60")
    try:
        r = _run(tmp_path, "--camera", "sim:straight", "--base",
                 f"ros2:/cmd_vel?domain={dds_domain}", "--duration", "4")
    finally:
        listener.terminate()
        _finish(listener)
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["base_scheme"] == "ros2" and summary["camera_pose_source"] == "commands"
    # the run sends every period (30 Hz for 4 s); discovery takes the first few
    assert len(rows) >= 0.6 * summary["loop"]["iterations"]
    assert sum(r["v"] > 0.3 for r in rows) >= 30, "the navigator drove forward"
    assert (rows[-1]["v"], rows[-1]["omega"]) == (0.0, 0.0), "a zero Twist is the last word"
    # what arrived is ROS 2's own CDR for those values (rosbags serializes independently)
    moving = next(r for r in rows if r["v"] > 0.3)
    rb = _rb("geometry_msgs/msg/Twist",
             linear=_rb_vec("geometry_msgs/msg/Vector3", moving["v"], 0.0, 0.0),
             angular=_rb_vec("geometry_msgs/msg/Vector3", 0.0, 0.0, moving["omega"]))
    assert bytes.fromhex(moving["cdr"]) == bytes(TS.serialize_cdr(rb, "geometry_msgs/msg/Twist"))


def test_odometry_from_a_ros2_robot_poses_the_camera_and_its_loss_is_a_fault(tmp_path,
                                                                              dds_domain):
    pytest.importorskip("lowres_nav.sim.render")
    # the robot lives 6 s from the first Twist it hears (at most 60 s), so however long
    # the run's start-up takes on a loaded machine (the kernel's warm-up comes before
    # the base opens), it drives for several seconds before the odometry stops
    robot = _peer("robot", tmp_path, "--domain", str(dds_domain), "--seconds", "60",
                  "--after-first-twist", "6", "--rate", "50",
                  "--out", str(tmp_path / "robot.json"))
    try:
        r = _run(tmp_path, "--camera", "sim:straight", "--base",
                 f"ros2:/cmd_vel?odom=/odom&domain={dds_domain}&timeout=0.5", "--duration", "30")
    finally:
        _finish(robot)
    assert r.returncode == 3, r.stderr
    assert r.stderr.strip().splitlines()[-1].startswith(
        "lowres-nav: fault: base link lost: no nav_msgs/Odometry on /odom for "), r.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["camera_pose_source"] == "odometry"
    odo = summary["odometry_final"]
    truth = json.loads((tmp_path / "robot.json").read_text())
    assert truth["twists"] > 50 and truth["x"] > 0.3
    assert odo["x"] == pytest.approx(truth["x"], abs=0.05)  # the last pose it published
    rows = (tmp_path / "run" / "odometry.csv").read_text().splitlines()
    assert rows[0] == "t,x,y,theta,v_left,v_right" and len(rows) > 30


@pytest.mark.parametrize("kind", ["image", "compressed"])
def test_ros2_camera_feeds_the_navigator(tmp_path, dds_domain, kind):
    cv2 = pytest.importorskip("cv2")
    frames = tmp_path / "frames"
    frames.mkdir()
    rng = np.random.default_rng(3)
    for i in range(5):
        img = rng.integers(0, 200, (120, 160, 3) if kind == "image" else (120, 160),
                           dtype=np.uint8)
        img[:20, 70:90] = 255
        cv2.imwrite(str(frames / f"f{i}.png"), img)
    topic = "/camera/image_raw" + ("/compressed" if kind == "compressed" else "")
    cam = _peer("camera", tmp_path, "--domain", str(dds_domain), "--topic", topic,
                "--type", kind, "--folder", str(frames), "--rate", "30", "--seconds", "60")
    try:
        r = _run(tmp_path, "--camera", f"ros2:{topic}?domain={dds_domain}", "--base", "record",
                 "--duration", "3", "--camera-timeout", "3")
    finally:
        cam.terminate()
        _finish(cam)
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["frames_processed"] >= 30 and summary["camera"]["frames_captured"] >= 30
    assert "unreadable" not in summary["camera"]


def _own_inet_sockets() -> list[tuple[str, str, int]]:
    """(protocol, bound address, port) of this process's IPv4/IPv6 sockets, from /proc."""
    import ipaddress

    inodes = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            link = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    out = []
    for proto in ("udp", "udp6", "tcp", "tcp6"):
        for line in Path(f"/proc/net/{proto}").read_text().splitlines()[1:]:
            f = line.split()
            if f[9] in inodes:
                hexip, hexport = f[1].split(":")
                raw = bytes.fromhex(hexip)
                # /proc prints each 32-bit word of the address in host (little-endian) order
                raw = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
                out.append((proto, str(ipaddress.ip_address(raw)), int(hexport, 16)))
    return out


@pytest.mark.skipif(not Path("/proc/net/udp").is_file(), reason="needs Linux /proc")
def test_dds_sends_only_from_a_loopback_socket(dds_domain):
    """With the loopback config Cyclone DDS binds its one sending socket to 127.0.0.1 (Linux
    routes a datagram from 127.0.0.1 only through the loopback device); its receive sockets
    are wildcard-bound and never send. Audit hooks cannot see these C sockets, /proc can."""
    base = open_base(f"ros2:/cmd_vel?domain={dds_domain}")
    try:
        base.send(0.1, 0.0)
        socks = [s for s in _own_inet_sockets() if s[0].startswith("udp")]
    finally:
        base.close()
    assert socks, "the DDS participant has UDP sockets"
    assert {addr for _, addr, _ in socks} <= {"0.0.0.0", "127.0.0.1"}, socks
    assert any(addr == "127.0.0.1" for _, addr, _ in socks), socks
