"""Robot geometry and limits from the [drive] table of the config file."""

import json

import numpy as np
import pytest

from firmware_bridge.kinematics import DriveConfig, drive_config_from_mapping, load_drive_config
from lowres_nav.config import load_config
from lowres_nav.cli import main


def test_drive_table_beside_the_navigator_keys(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text("[navigator]\nv_cruise = 0.3\n\n[drive]\nwheel_base_m = 0.5\n"
                    "wheel_radius_m = 0.1\ngear_ratio = 9\nright_sign = -1\n")
    drive = load_drive_config(path)
    assert drive == DriveConfig(wheel_base_m=0.5, wheel_radius_m=0.1, gear_ratio=9.0, right_sign=-1)
    assert load_config(path).v_cruise == 0.3  # the navigator ignores [drive]
    plain = tmp_path / "nav.toml"
    plain.write_text("v_cruise = 0.3\n")
    assert load_drive_config(plain) is None


@pytest.mark.parametrize("table, words", [
    ({"wheelbase": 0.4}, "unknown drive key 'wheelbase'"),
    ({"max_v": -1.0}, "max_v"),
    ({"max_v": "fast"}, "max_v"),
    ({"left_sign": 2}, "left_sign"),
])
def test_bad_drive_keys_are_named(table, words):
    with pytest.raises(ValueError, match=words):
        drive_config_from_mapping(table)


def test_run_uses_the_drive_table(tmp_path, capsys):
    cv2 = pytest.importorskip("cv2")
    frames = tmp_path / "seq"
    frames.mkdir()
    rng = np.random.default_rng(0)
    for i in range(6):
        cv2.imwrite(str(frames / f"f{i}.png"), rng.integers(0, 200, (48, 64), dtype=np.uint8))
    cfg = tmp_path / "robot.toml"
    cfg.write_text("[drive]\nwheel_base_m = 0.55\nmax_v = 0.2\n")
    rc = main(["run", "--camera", str(frames), "--base", "record", "--config", str(cfg),
               "--log", str(tmp_path / "log"), "--rate", "100", "--quiet"])
    assert rc == 0, capsys.readouterr().err
    summary = json.loads((tmp_path / "log" / "summary.json").read_text())
    assert summary["drive"]["wheel_base_m"] == 0.55 and summary["drive"]["max_v"] == 0.2
    bad = tmp_path / "bad.toml"
    bad.write_text("[drive]\nwheels = 2\n")
    assert main(["run", "--camera", str(frames), "--base", "record", "--config", str(bad),
                 "--log", str(tmp_path / "log2"), "--quiet"]) == 2
    assert "unknown drive key 'wheels'" in capsys.readouterr().err
