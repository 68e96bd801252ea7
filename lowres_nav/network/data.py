"""Reading labelled sequences for the route classifiers.

Accepted folders:

* a simulator or live run folder with ``sequence/`` (``frame_*.png`` and
  ``odometry.csv``, as ``lowres-nav sim --record`` writes), and in the simulator
  ``trajectory.csv`` beside it (the true poses, one row per frame);
* such a ``sequence/`` folder itself;
* a teach-and-repeat route folder (``manifest.json``, ``keyframes.npz``,
  ``keyframes.csv``: the keyframes and their odometry poses).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .. import metrics
from ..errors import InputError
from ..runlog import read_json


@dataclass
class Sequence:
    frames: np.ndarray  # (n, 24, 32) uint8
    odom: np.ndarray  # (n, 3) x, y, theta
    truth: np.ndarray | None  # (n, 3) or None
    source: str


def _read_xyz(path: Path, cols: tuple[str, str, str]) -> np.ndarray:
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
        return np.array([[float(r[c]) for c in cols] for r in rows], dtype=float)
    except (OSError, KeyError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the poses ({exc})") from None


def load_sequence(folder: str | Path) -> Sequence:
    d = Path(folder)
    if not d.is_dir():
        raise InputError(f"no such folder: {d}")
    if (d / "manifest.json").is_file() and (d / "keyframes.npz").is_file():
        try:
            images = np.load(d / "keyframes.npz")["images"]
        except (OSError, KeyError, ValueError) as exc:
            raise InputError(f"{d}: cannot read keyframes.npz ({exc})") from None
        odom = _read_xyz(d / "keyframes.csv", ("x", "y", "theta"))
        if len(odom) != len(images):
            raise InputError(f"{d}: {len(images)} keyframe images but {len(odom)} poses")
        frames = np.stack([metrics.downsample(im) for im in images]) if len(images) else images
        return Sequence(frames, odom, None, str(d))
    seq = d / "sequence" if (d / "sequence").is_dir() else d
    files = sorted(seq.glob("frame_*.png"))
    if not files or not (seq / "odometry.csv").is_file():
        raise InputError(f"{d}: not a run folder with sequence/ (frame_*.png, odometry.csv) "
                         "nor a teach route folder (manifest.json, keyframes.npz)")
    odom = _read_xyz(seq / "odometry.csv", ("x", "y", "theta"))
    if len(odom) != len(files):
        raise InputError(f"{seq}: {len(files)} frames but {len(odom)} odometry rows")
    frames = []
    for f in files:
        img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise InputError(f"{f}: not a readable image")
        frames.append(metrics.downsample(img))
    truth = None
    traj = seq.parent / "trajectory.csv"
    if seq.name == "sequence" and traj.is_file():
        t = _read_xyz(traj, ("x", "y", "theta"))
        truth = t if len(t) == len(files) else None
    return Sequence(np.stack(frames), odom, truth, str(d))


def teach_incomplete(folder: str | Path) -> str | None:
    """Why a run folder must not teach a route model, or None when it may.

    A model repeats what its teach run did, so an instructed run whose ``summary.json``
    route table says ``completed: false`` (it took other branches, fewer or more than
    instructed, or stopped early) teaches a wrong route. Returns one line naming the
    instructions and the branches taken; None for a completed route, for a run without
    a route table (not instructed) and for a folder without ``summary.json`` (a teach
    route folder, a live recording)."""
    d = Path(folder)
    if d.name == "sequence" and not (d / "summary.json").is_file():
        d = d.parent
    path = d / "summary.json"
    if not path.is_file():
        return None
    summ = read_json(path, "run summary")
    route = summ.get("route") if isinstance(summ, dict) else None
    if not isinstance(route, dict) or route.get("completed", True):
        return None
    short = ",".join(str(x)[:1].upper() for x in route.get("taken", [])) or "-"
    want = ",".join(str(x)[:1].upper() for x in route.get("instructions", [])) or "-"
    why = summ.get("stop_reason") or "stopped"
    return (f"{d}: the teach run did not complete its route (instructed {want}, took "
            f"{short}; {why})")
