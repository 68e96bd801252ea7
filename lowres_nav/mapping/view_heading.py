"""The robot's heading relative to the corridor, seen in its own 32x24 frames.

The ceiling lights of a corridor hang in rows parallel to its axis (a centre row,
two rows, or a row beside the centre). A pinhole camera images every line parallel
to the axis as a line through one point, the axis's vanishing point, which lies on
the horizon row ``cy + f tan(tilt)`` (``tilt`` > 0 looks up) and in the column
``cx + f tan(phi) / cos(tilt)``, where ``phi`` is the robot's heading minus the axis
(rad, > 0 turned left, ROS REP 103: the scene then moves right in the image).
The vanishing column does not depend on where across the corridor the robot is:
that only changes the line's slope. The mean column of the light pixels, which
the navigator centres on, depends on both (a robot 0.13 m off the centre line and
turned 1.5 degrees toward it sees its lights in the middle), so it cannot tell the
heading from the lateral offset; the line through the light pixels can.

:func:`light_line_heading`: the light pixels of one frame (the navigator's own
peak-light detector, default configuration), a straight line ``column = a + b (row
- horizon_row)`` fitted through them by least squares weighted by each pixel's
strength above the acceptance level, ``phi = atan((a - cx) cos(tilt) / f)``. NaN
when fewer than ``min_pixels`` light pixels or they span fewer than ``min_rows``
rows (one light alone has no direction), or when the line leans by more than
``max_slope`` columns per row (a crossing corridor's lights, seen across the view).

:class:`FrameHeadings` reads a run folder's recorded frames (``sequence/frame_NNNNNN.png``,
what ``sim --record`` writes, one per frames.csv row), so the map can measure the
heading on the frames it needs (:func:`~lowres_nav.mapping.odometry.correct_heading_axes`
uses it for the first corridor's axis). Pinhole lenses only.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np

from .. import metrics
from ..config import NavigatorConfig

SEQUENCE_DIR = "sequence"


def _summary_camera(run_dir: Path) -> dict:
    try:
        cam = json.loads((run_dir / "summary.json").read_text(encoding="utf-8")).get("camera")
    except (OSError, ValueError, AttributeError):
        return {}
    return cam if isinstance(cam, dict) else {}


def light_params(cfg: NavigatorConfig | None = None) -> dict:
    """The navigator's peak-light detector settings (as it passes them to
    :func:`lowres_nav.metrics.peak_lights`)."""
    cfg = cfg if cfg is not None else NavigatorConfig()
    return {"threshold": cfg.light_threshold, "contrast": cfg.light_contrast,
            "ratio": cfg.light_ratio, "ceiling_ratio": cfg.light_ceiling_ratio,
            "spread": cfg.light_spread, "background_px": cfg.light_background_px,
            "reject_low": cfg.reject_low_bright, "streak_rows": cfg.light_streak_rows,
            "streak_mid": cfg.light_streak_mid, "ceiling_quantile": cfg.light_ceiling_quantile,
            "outward_px": cfg.light_outward_px}


def camera_geometry(width: int, height: int, hfov_deg: float, tilt_deg: float
                    ) -> tuple[float, float, float, float]:
    """(f px, cx px, cy px, horizon row px) of a pinhole camera with square pixels."""
    f = 0.5 * width / math.tan(math.radians(hfov_deg) / 2.0)
    cx, cy = 0.5 * (width - 1), 0.5 * (height - 1)
    return f, cx, cy, cy + f * math.tan(math.radians(tilt_deg))


def line_heading(rows: np.ndarray, cols: np.ndarray, weights: np.ndarray, *, f: float,
                 cx: float, horizon_row: float, tilt_rad: float, min_pixels: int = 3,
                 min_rows: int = 2, max_slope: float = 1.5, trim_px: float = 1.5,
                 trim_rounds: int = 3) -> float:
    """Heading (rad) from the pixels of lines parallel to the corridor axis (see the
    module docstring); NaN when the pixels do not give one."""
    rows = np.asarray(rows, dtype=float)
    cols = np.asarray(cols, dtype=float)
    w = np.asarray(weights, dtype=float)
    if rows.size < min_pixels or np.ptp(rows) + 1 < min_rows or not np.all(w > 0):
        return math.nan
    keep = np.ones(rows.size, dtype=bool)
    for _ in range(trim_rounds + 1):
        sw = np.sqrt(w[keep] / w[keep].sum())
        design = np.column_stack([np.ones(keep.sum()), rows[keep] - horizon_row]) * sw[:, None]
        (a, b), *_ = np.linalg.lstsq(design, cols[keep] * sw, rcond=None)
        # lights of another row (a crossing corridor's, seen across the view) lie off the
        # line: drop the pixels farther from it than trim_px and fit again
        far = np.abs(cols - (a + b * (rows - horizon_row))) > trim_px
        new_keep = ~far
        if new_keep.sum() < min_pixels or np.ptp(rows[new_keep]) + 1 < min_rows:
            return math.nan
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    if abs(b) > max_slope:
        return math.nan
    return math.atan((a - cx) * math.cos(tilt_rad) / f)


def light_line_heading(img: np.ndarray, *, hfov_deg: float = 64.0, tilt_deg: float = 0.0,
                       params: dict | None = None, **kw) -> float:
    """Heading of the robot relative to the lights' rows (rad, > 0 turned left) in one
    frame of any size (downsampled to 32x24 as the navigator does); NaN when not seen."""
    small = metrics.downsample(img)
    h, w = small.shape[:2]
    keep, weight, _ = metrics.peak_lights(small, **(params if params is not None else light_params()))
    if keep.size == 0:
        return math.nan
    f, cx, _, horizon = camera_geometry(w, h, hfov_deg, tilt_deg)
    return line_heading(keep // w, keep % w, weight, f=f, cx=cx, horizon_row=horizon,
                        tilt_rad=math.radians(tilt_deg), **kw)


class FrameHeadings:
    """Per-frame :func:`light_line_heading` of a run folder's recorded frames, on demand.

    ``FrameHeadings.of_run(run_dir, hfov_deg, tilt_deg)`` is None when the folder has
    no ``sequence/frame_000000.png``. Calling the object with frame indices returns
    their headings (rad; NaN where the lights give none or the frame is missing).
    """

    def __init__(self, folder: str | Path, *, hfov_deg: float, tilt_deg: float,
                 params: dict | None = None) -> None:
        self.folder = Path(folder)
        self.hfov_deg, self.tilt_deg = float(hfov_deg), float(tilt_deg)
        self.params = params if params is not None else light_params()

    @classmethod
    def of_run(cls, run_dir: str | Path, *, hfov_deg: float | None = None,
               tilt_deg: float | None = None) -> "FrameHeadings | None":
        """The recorded frames of a run folder, or None: no ``sequence/frame_000000.png``,
        or a camera that is not a pinhole. The lens's ``hfov_deg`` / ``tilt_deg`` not given
        are read from the folder's summary.json ``camera`` entry (what ``sim`` writes);
        None when it has neither."""
        folder = Path(run_dir) / SEQUENCE_DIR
        if not (folder / "frame_000000.png").is_file():
            return None
        cam = _summary_camera(Path(run_dir))
        if cam.get("lens", "pinhole") != "pinhole":
            return None
        hfov = hfov_deg if hfov_deg is not None else cam.get("hfov_deg")
        tilt = tilt_deg if tilt_deg is not None else cam.get("tilt_deg")
        if hfov is None or tilt is None:
            return None
        return cls(folder, hfov_deg=float(hfov), tilt_deg=float(tilt))

    def __call__(self, indices) -> np.ndarray:
        idx = np.asarray(indices, dtype=int)
        out = np.full(idx.shape, math.nan)
        for k, i in enumerate(idx):
            img = cv2.imread(str(self.folder / f"frame_{int(i):06d}.png"), cv2.IMREAD_GRAYSCALE)
            if img is not None:
                out[k] = light_line_heading(img, hfov_deg=self.hfov_deg, tilt_deg=self.tilt_deg,
                                            params=self.params)
        return out
