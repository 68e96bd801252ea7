"""The contact-sheet command (``python -m lowres_nav.events.sheet``)."""

import cv2
import numpy as np

from lowres_nav.events.core import Events
from lowres_nav.events.io import write_events
from lowres_nav.events.sheet import main


def test_sheet_command_writes_the_tiles_asked_for(tmp_path, capsys):
    n = 4000
    t = np.linspace(0, 600_000, n).astype(np.int64)
    x = (np.arange(n) % 128).astype(np.uint16)
    ev = Events(t, x, (np.arange(n) // 128 % 128).astype(np.uint16), np.arange(n) % 2 == 0)
    write_events(tmp_path / "e.npy", ev, 128, 128)
    assert main([str(tmp_path / "e.npy"), str(tmp_path / "s.png"), "--tiles", "4",
                 "--columns", "2", "--tile-height", "60"]) == 0
    img = cv2.imread(str(tmp_path / "s.png"))
    # 2 rows of 60 px tiles, a 6 px gap and a 26 px header
    assert img.shape[0] == 26 + 2 * 60 + 6
    (tmp_path / "not.txt").write_text("hello\n")
    assert main([str(tmp_path / "not.txt"), str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lowres-nav: error:")
