"""The MAVLink (ArduPilot Rover) base against a pymavlink peer on 127.0.0.1."""

from __future__ import annotations

import hashlib
import logging
import os
import warnings

import pytest

from .fb_helpers import MavPeer, wait_for
from firmware_bridge import BaseError, open_base
from firmware_bridge.mavlink import MAV_FRAME_BODY_NED, TYPE_MASK_VX_YAWRATE, load_signing_key


@pytest.fixture
def peer():
    peers = []

    def make(**kw):
        p = MavPeer(**kw)
        peers.append(p)
        return p

    yield make
    for p in peers:
        p.close()


def test_heartbeat_and_velocity_setpoints(peer):
    p = peer()
    with open_base(f"mavlink:udpout:127.0.0.1:{p.port}?sysid=250") as base:
        assert wait_for(base.healthy), base.fault
        base.send(0.3, 0.5)  # REP 103: turn left
        base.send(-0.2, -0.25)
        assert wait_for(lambda: len(p.of_type("SET_POSITION_TARGET_LOCAL_NED")) >= 3)
        # healthy() holds from the start (no fault yet); the mode comes with the vehicle's
        # first heartbeat, which a loaded machine may deliver after the setpoints
        assert wait_for(lambda: base.vehicle_mode == 15), base.vehicle_mode
    assert wait_for(lambda: len(p.of_type("SET_POSITION_TARGET_LOCAL_NED")) >= 5)
    beats = p.of_type("HEARTBEAT")
    assert beats and all(b.get_srcSystem() == 250 and b.type == 6 for b in beats)  # GCS
    sp = p.of_type("SET_POSITION_TARGET_LOCAL_NED")
    assert all(m.coordinate_frame == MAV_FRAME_BODY_NED and m.type_mask == 1511 ==
               TYPE_MASK_VX_YAWRATE and m.target_system == 1 for m in sp)
    assert (sp[0].vx, sp[0].yaw_rate) == (0.0, 0.0)  # a stop goes out first
    moving = [(round(m.vx, 6), round(m.yaw_rate, 6)) for m in sp if m.vx or m.yaw_rate]
    assert moving == [(0.3, -0.5), (-0.2, 0.25)]  # NED yaw rate > 0 turns right
    assert (sp[-1].vx, sp[-1].yaw_rate) == (0.0, 0.0)  # and a zero last, on close
    assert sp[-1].get_msgbuf()[0] == 0xFD  # MAVLink 2


def test_odometry_is_converted_to_rep103_and_other_systems_are_ignored(peer):
    p = peer()
    with open_base(f"mavlink:udpout:127.0.0.1:{p.port}") as base:
        assert base.odometry() is None
        p.pose = (2.0, 1.0, 0.5, 0.0, 0.3, 0.1)  # north 2 m, east 1 m, yaw 0.3 rad clockwise
        odo = wait_for(base.odometry)
        assert (odo.x, odo.y) == (2.0, -1.0)
        assert odo.theta == pytest.approx(-0.3, abs=1e-6)
        # forward speed 0.5 cos(0.3); yawspeed NED 0.1 -> omega -0.1 -> right wheel slower
        v = 0.5 * 0.955336489
        assert 0.5 * (odo.v_left + odo.v_right) == pytest.approx(v, rel=1e-5)
        assert odo.v_left - odo.v_right == pytest.approx(0.1 * base.drive.wheel_base_m, rel=1e-4)
        p.pose = None
        before = base.ignored_messages
        p.send_as(7, lambda mav: mav.local_position_ned_send(0, 50.0, 50.0, 0, 0, 0, 0))
        p.send_as(7, lambda mav: mav.heartbeat_send(10, 3, 1, 0, 4))
        assert wait_for(lambda: base.ignored_messages >= before + 2)
        assert base.odometry().x == 2.0
        assert wait_for(lambda: base.vehicle_mode == 15), base.vehicle_mode  # sysid 7's mode ignored


def test_link_loss_when_the_vehicle_heartbeat_stops(peer):
    p = peer()
    with open_base(f"mavlink:udpout:127.0.0.1:{p.port}?link_timeout=0.3") as base:
        assert wait_for(base.healthy)
        p.beating.clear()
        assert wait_for(lambda: not base.healthy())
        assert base.fault.startswith("no MAVLink heartbeat from sysid 1 for")


def test_no_vehicle_at_all_is_link_loss(peer):
    p = peer()
    p.beating.clear()
    with open_base(f"mavlink:udpout:127.0.0.1:{p.port}?link_timeout=0.2&target=0") as base:
        assert wait_for(lambda: not base.healthy())
        assert "from any vehicle" in base.fault


def test_arm_and_mode_are_opt_in(peer):
    p = peer()
    with open_base(f"mavlink:udpout:127.0.0.1:{p.port}") as base:
        assert wait_for(base.healthy)
        base.send(0.1, 0.0)
        assert wait_for(lambda: len(p.of_type("SET_POSITION_TARGET_LOCAL_NED")) >= 2)
    assert p.of_type("COMMAND_LONG") == []
    p2 = peer()
    with open_base(f"mavlink:udpout:127.0.0.1:{p2.port}?arm=1&set_mode=1") as base:
        assert wait_for(lambda: len(p2.of_type("COMMAND_LONG")) >= 2)
    assert wait_for(lambda: len(p2.of_type("COMMAND_LONG")) >= 3)
    cmds = [(m.command, m.param1, m.param2) for m in p2.of_type("COMMAND_LONG")]
    assert cmds == [(176, 1.0, 15.0), (400, 1.0, 0.0), (400, 0.0, 0.0)]  # GUIDED, arm, disarm


def test_signed_link(peer, tmp_path):
    key_file = tmp_path / "key"
    key_file.write_text("correct horse battery staple\n")
    os.chmod(key_file, 0o600)
    key = hashlib.sha256(b"correct horse battery staple").digest()
    p = peer(key=key)
    unsigned = peer()  # a peer without the key: our base must ignore its heartbeats
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a 0600 key file draws no warning
        base = open_base(f"mavlink:udpout:127.0.0.1:{p.port}?signing_key={key_file}")
        base2 = open_base(f"mavlink:udpout:127.0.0.1:{unsigned.port}?signing_key={key_file}"
                          f"&link_timeout=0.5")
    try:
        assert base.signed
        assert wait_for(base.healthy)  # signed heartbeats accepted
        base.send(0.2, 0.0)
        assert wait_for(lambda: any(m.vx == pytest.approx(0.2)
                                    for m in p.of_type("SET_POSITION_TARGET_LOCAL_NED")))
        assert all(m._signed for m in p.of_type("SET_POSITION_TARGET_LOCAL_NED"))
        assert p.conn.mav.signing.goodsig_count > 0 and p.conn.mav.signing.badsig_count == 0
        assert wait_for(lambda: not base2.healthy())  # unsigned heartbeats rejected
        assert unsigned.of_type("HEARTBEAT") and unsigned.conn.clients
    finally:
        base.close()
        base2.close()


def test_signing_key_formats_and_permissions(tmp_path, caplog):
    raw = bytes(range(1, 33))
    f = tmp_path / "raw.key"
    f.write_bytes(raw)
    os.chmod(f, 0o600)
    assert load_signing_key(f) == raw
    f.write_text(raw.hex().upper() + "\n")
    assert load_signing_key(f) == raw
    f.write_text("  my passphrase \n")
    assert load_signing_key(f) == hashlib.sha256(b"my passphrase").digest()
    f.write_text("\n")
    with pytest.raises(BaseError, match="holds no key"):
        load_signing_key(f)
    with pytest.raises(BaseError, match="cannot read signing key file"):
        load_signing_key(tmp_path / "missing")
    f.write_text(raw.hex())
    os.chmod(f, 0o644)
    caplog.set_level(logging.DEBUG)
    with pytest.warns(UserWarning, match=r"accessible by group/others \(mode 0644\); run: chmod 600"):
        assert load_signing_key(f) == raw
    assert raw.hex() not in caplog.text and raw.hex().upper() not in caplog.text


def test_bad_connection_string_is_a_base_error():
    with pytest.raises(BaseError, match="cannot open MAVLink connection"):
        open_base("mavlink:udpout:127.0.0.1")  # no port
