"""`lowres-nav profile` runs and prints a complete table (no timing assertions)."""

import json

from lowres_nav.cli import main
from lowres_nav.profile import STAGES


def test_profile_table_is_complete(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["profile", "--frames", "60", "--source", "sim:straight", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    for stage in STAGES:
        assert stage in text
    for words in ("total (no stage timers)", "total (stage timers on)", "frames per second",
                  "CPU share at 30 Hz", "step / floor", "stage timers change"):
        assert words in text
    data = json.loads(out.read_text())
    assert [s["stage"] for s in data["stages"]] == list(STAGES)
    assert all(s["median_us"] > 0 for s in data["stages"])
    assert data["total"]["median_us"] > 0 and data["fps_one_core"] > 0


def test_profile_default_source_and_bad_size(capsys):
    assert main(["profile", "--frames", "12", "--size", "160x120"]) == 0
    assert "160x120" in capsys.readouterr().out
    assert main(["profile", "--size", "big"]) == 2
    assert "--size" in capsys.readouterr().err
