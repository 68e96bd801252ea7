"""The seen heading of a run folder's recorded frames, for the map.

:class:`FrameHeadings` reads a run folder's recorded frames (``sequence/frame_NNNNNN.png``,
what ``sim --record`` writes, one per frames.csv row) and measures on each the robot's
heading relative to the corridor axis with the percept
:func:`lowres_nav.vanishing.light_line_heading` (the vanishing point of the ceiling
lights' rows), on the frames the map asks for
(:func:`~lowres_nav.mapping.odometry.correct_heading_axes` uses it for the first
corridor's axis). Pinhole and fisheye lenses.

:func:`wall_headings`: the same misalignment from the floor-wall lines' vanishing column
that the navigator logs per frame (frames.csv ``wall_vp_col``,
:func:`lowres_nav.corridor_offset.corridor_offset`); no recorded frames needed. The map
uses it for the first axis where the lights' view gives none.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np

from ..column_angle import column_angle
from ..vanishing import DEFAULT_HFOV_DEG, light_line_heading, light_params

SEQUENCE_DIR = "sequence"
# the crossings that make a vanishing point: any two light runs define a line, so one pair
# alone is no evidence of a row of lights (a light and a bright patch of wall cross the
# horizon row anywhere); the map asks for two pairs agreeing (three runs on one row of
# lights, or two rows of two). On the simulator's recorded runs one pair had put the first
# axis of `t-junction` s0 1 degree off; three pairs leave too few frames in `dim`
VIEW_MIN_PAIRS = 2
WALL_COLUMN = "wall_vp_col"  # frames.csv: the floor-wall lines' vanishing column, px
WORK_SIZE = (32, 24)  # the navigator's working image (width, height), px


def _summary_camera(run_dir: Path) -> dict:
    try:
        cam = json.loads((run_dir / "summary.json").read_text(encoding="utf-8")).get("camera")
    except (OSError, ValueError, AttributeError):
        return {}
    return cam if isinstance(cam, dict) else {}


def _run_camera(run_dir, hfov_deg, tilt_deg, camera):
    """``(hfov_deg, tilt_deg, lens, k1, k2)`` of a run folder's camera: ``hfov_deg`` /
    ``tilt_deg`` when given, else (and the lens) from ``camera`` (a summary.json
    ``camera`` entry) or the folder's summary.json (a pinhole when it names no lens; the
    field of view defaults to 64 degrees). None for a lens that is neither a pinhole nor a
    fisheye with its ``k1`` (and ``k2``), or a tilt known from neither."""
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
    return hfov, tilt, lens, k1, k2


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
        cam = _run_camera(run_dir, hfov_deg, tilt_deg, camera)
        if cam is None:
            return None
        hfov, tilt, lens, k1, k2 = cam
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


def wall_headings(vp_col, *, hfov_deg: float, tilt_deg: float, lens: str = "pinhole",
                  k1: float = 0.0, k2: float = 0.0, size: tuple[int, int] = WORK_SIZE
                  ) -> np.ndarray:
    """Per frame, the robot's heading minus the corridor's axis (rad, > 0: turned left of
    it; NaN where ``vp_col`` is NaN) from the column ``vp_col`` (px of the ``size`` working
    image) where the floor-wall lines meet: the axis's vanishing point, on the horizon row.
    A pinhole pitched up by ``tilt_deg`` puts the axis turned ``phi`` to the robot's right
    in column ``cx + f tan(phi) / cos(tilt)``; a fisheye's column is mapped to a level
    pinhole first (:func:`lowres_nav.vanishing.fisheye_to_level`; the lines are fitted
    straight to its bent floor edges, so there it is near the centre only that it is
    exact)."""
    w, h = size
    return np.asarray(column_angle(np.asarray(vp_col, dtype=float), hfov_deg=hfov_deg,
                                   tilt_deg=tilt_deg, lens=lens, k1=k1, k2=k2, width=w,
                                   height=h), dtype=float)


def wall_headings_of_run(run_dir: str | Path, vp_col=None, *, hfov_deg: float | None = None,
                         tilt_deg: float | None = None, camera: dict | None = None
                         ) -> np.ndarray | None:
    """:func:`wall_headings` of a run folder: its frames.csv ``wall_vp_col`` (or ``vp_col``,
    one entry per frame, when given), the camera as for :meth:`FrameHeadings.of_run`. None
    when there is no such column or no finite entry in it, or the camera is not known."""
    if vp_col is None:
        from ..runlog import read_frames_csv

        try:
            vp_col = read_frames_csv(Path(run_dir) / "frames.csv").get(WALL_COLUMN)
        except (OSError, ValueError):
            return None
    if vp_col is None:
        return None
    col = np.asarray(vp_col, dtype=float)
    if not np.isfinite(col).any():
        return None
    cam = _run_camera(run_dir, hfov_deg, tilt_deg, camera)
    if cam is None:
        return None
    hfov, tilt, lens, k1, k2 = cam
    try:
        return wall_headings(col, hfov_deg=float(hfov), tilt_deg=float(tilt), lens=lens,
                             k1=k1, k2=k2)
    except (TypeError, ValueError):
        return None


class BothHeadings:
    """Two per-frame seen misalignments in one (a callable like :class:`FrameHeadings`):
    their mean on frames where both have one, else the one there is (rad, NaN where
    neither). The lights' rows and the floor-wall lines are different features of the
    image, so their errors at 32x24 pixels (where the features fall on the pixel grid) are
    their own: the mean of two halves the spread of either."""

    def __init__(self, first, second) -> None:
        self.first, self.second = first, second

    def __call__(self, indices) -> np.ndarray:
        idx = np.asarray(indices, dtype=int)
        a, b = (np.asarray(v(idx) if callable(v) else np.asarray(v, dtype=float)[idx],
                           dtype=float) for v in (self.first, self.second))
        both = np.isfinite(a) & np.isfinite(b)
        return np.where(both, 0.5 * (a + b), np.where(np.isfinite(a), a, b))


def run_views(run_dir: str | Path, vp_col=None, *, hfov_deg: float | None = None,
              tilt_deg: float | None = None, camera: dict | None = None):
    """``(view_heading, wall_heading)`` of a run folder for
    :func:`~lowres_nav.mapping.odometry.correct_heading_axes`: the lights' view of the
    recorded frames (:meth:`FrameHeadings.of_run`) and the walls' (:func:`wall_headings_of_run`),
    either None when the folder cannot give it. Behind a pinhole lens, whose floor-wall
    lines are straight, the view is both at once (:class:`BothHeadings`); behind a fisheye
    the lines are fitted straight to bent edges and the walls' view only stands in where
    the lights give no first axis (on the simulator's `wide` `clinic` s0 the mean of the two
    put the first axis further off than the lights alone)."""
    view = FrameHeadings.of_run(run_dir, hfov_deg=hfov_deg, tilt_deg=tilt_deg, camera=camera)
    walls = wall_headings_of_run(run_dir, vp_col, hfov_deg=hfov_deg, tilt_deg=tilt_deg,
                                 camera=camera)
    if view is not None and walls is not None and view.lens == "pinhole":
        view = BothHeadings(view, walls)
    return view, walls


def corrected_run_path(run_dir: str | Path, t, mode, raw, *, hfov_deg: float | None = None,
                       tilt_deg: float | None = None, camera: dict | None = None,
                       vp_col=None):
    """The maps' corrected path of a run folder: :func:`~lowres_nav.mapping.odometry.
    correct_heading_axes` with the first axis seen in the folder's recorded frames and on
    its walls (frames.csv's ``wall_vp_col`` or ``vp_col``) as :func:`run_views` gives them,
    else from the odometry alone."""
    from .odometry import correct_heading_axes

    view, walls = run_views(run_dir, vp_col, hfov_deg=hfov_deg, tilt_deg=tilt_deg,
                            camera=camera)
    return correct_heading_axes(t, mode, raw, view_heading=view, wall_heading=walls)
