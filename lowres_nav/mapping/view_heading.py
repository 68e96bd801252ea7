"""The seen heading of a run folder's recorded frames, for the map.

:class:`FrameHeadings` reads a run folder's recorded frames (``sequence/frame_NNNNNN.png``,
what ``sim --record`` writes, one per frames.csv row) and measures on each the robot's
heading relative to the corridor axis with the percept
:func:`lowres_nav.vanishing.light_line_heading` (the vanishing point of the ceiling
lights' rows), on the frames the map asks for
(:func:`~lowres_nav.mapping.odometry.correct_heading_axes` uses it for the first
corridor's axis). Pinhole and fisheye lenses.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np

from ..vanishing import DEFAULT_HFOV_DEG, light_line_heading, light_params

SEQUENCE_DIR = "sequence"
# the crossings that make a vanishing point: any two light runs define a line, so one pair
# alone is no evidence of a row of lights (a light and a bright patch of wall cross the
# horizon row anywhere); the map asks for two pairs agreeing (three runs on one row of
# lights, or two rows of two). On the simulator's recorded runs one pair had put the first
# axis of `t-junction` s0 1 degree off; three pairs leave too few frames in `dim`
VIEW_MIN_PAIRS = 2


def _summary_camera(run_dir: Path) -> dict:
    try:
        cam = json.loads((run_dir / "summary.json").read_text(encoding="utf-8")).get("camera")
    except (OSError, ValueError, AttributeError):
        return {}
    return cam if isinstance(cam, dict) else {}


class FrameHeadings:
    """Per-frame :func:`light_line_heading` of a run folder's recorded frames, on demand.

    ``FrameHeadings.of_run(run_dir, hfov_deg, tilt_deg)`` is None when the folder has
    no ``sequence/frame_000000.png``. Calling the object with frame indices returns
    their headings (rad; NaN where the lights give none or the frame is missing, or where
    fewer than ``min_pairs`` pairs of light runs cross the horizon row at the vanishing
    point: :data:`VIEW_MIN_PAIRS`).
    """

    def __init__(self, folder: str | Path, *, hfov_deg: float, tilt_deg: float,
                 params: dict | None = None, lens: str = "pinhole", k1: float = 0.0,
                 k2: float = 0.0, min_pairs: int = VIEW_MIN_PAIRS) -> None:
        self.folder = Path(folder)
        self.hfov_deg, self.tilt_deg = float(hfov_deg), float(tilt_deg)
        self.lens, self.k1, self.k2 = lens, float(k1), float(k2)
        self.params = params if params is not None else light_params()
        self.min_pairs = int(min_pairs)  # light_line_heading's: agreeing pairs of light runs
        self._seen: dict[int, float] = {}  # frame index -> heading, each frame read once

    @classmethod
    def of_run(cls, run_dir: str | Path, *, hfov_deg: float | None = None,
               tilt_deg: float | None = None, camera: dict | None = None
               ) -> "FrameHeadings | None":
        """The recorded frames of a run folder, or None: no ``sequence/frame_000000.png``,
        or a lens that is neither a pinhole nor a fisheye with its ``k1`` (and ``k2``).
        ``hfov_deg`` / ``tilt_deg`` not given, and the lens, are read from the folder's
        summary.json ``camera`` entry (what ``sim`` writes; a pinhole when it names none),
        or from ``camera`` (an entry of that form) when given: the simulator maps its run
        before it writes summary.json. None when the tilt is known from neither (the
        field of view defaults to 64 degrees)."""
        folder = Path(run_dir) / SEQUENCE_DIR
        if not (folder / "frame_000000.png").is_file():
            return None
        cam = camera if isinstance(camera, dict) else _summary_camera(Path(run_dir))
        lens = cam.get("lens", "pinhole")
        if lens not in ("pinhole", "fisheye") or (lens == "fisheye" and "k1" not in cam):
            return None
        hfov = hfov_deg if hfov_deg is not None else cam.get("hfov_deg", DEFAULT_HFOV_DEG)
        tilt = tilt_deg if tilt_deg is not None else cam.get("tilt_deg")
        if tilt is None:
            return None
        try:
            k1, k2 = (float(cam.get(k, 0.0)) for k in ("k1", "k2")) if lens == "fisheye" \
                else (0.0, 0.0)
        except (TypeError, ValueError):
            return None
        return cls(folder, hfov_deg=float(hfov), tilt_deg=float(tilt), lens=lens, k1=k1, k2=k2)

    def __call__(self, indices) -> np.ndarray:
        idx = np.asarray(indices, dtype=int)
        out = np.full(idx.shape, math.nan)
        for k, i in enumerate(idx):
            if int(i) not in self._seen:
                img = cv2.imread(str(self.folder / f"frame_{int(i):06d}.png"),
                                 cv2.IMREAD_GRAYSCALE)
                self._seen[int(i)] = math.nan if img is None else light_line_heading(
                    img, hfov_deg=self.hfov_deg, tilt_deg=self.tilt_deg, params=self.params,
                    lens=self.lens, k1=self.k1, k2=self.k2, min_pairs=self.min_pairs)
            out[k] = self._seen[int(i)]
        return out


def corrected_run_path(run_dir: str | Path, t, mode, raw, *, hfov_deg: float | None = None,
                       tilt_deg: float | None = None, camera: dict | None = None):
    """The maps' corrected path of a run folder: :func:`~lowres_nav.mapping.odometry.
    correct_heading_axes` with the first axis seen in the folder's recorded frames when it
    has them (:meth:`FrameHeadings.of_run`), else from the odometry alone."""
    from .odometry import correct_heading_axes

    view = FrameHeadings.of_run(run_dir, hfov_deg=hfov_deg, tilt_deg=tilt_deg, camera=camera)
    return correct_heading_axes(t, mode, raw, view_heading=view)
