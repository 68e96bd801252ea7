"""Build the map of a run folder, and score it against ground truth.

:func:`finish_run` is the one call the simulator and the live loop make when a
run ends; ``lowres-nav map RUN_DIR`` calls :func:`make_map`.

**How a detection is matched to a true landmark.** The centre of a side strip
looks out at an angle ``a`` from the optical axis (about 28 degrees), so a door
``l`` metres to the side of the robot is in the strip when it is
``E = l / tan(a)`` metres ahead; for the corridor half width ``w`` that is the
map's ``lookahead_m`` (1.9 m for ``w`` = 1 m), so ``E = l * lookahead_m / w``.
Using the robot's *true* pose (``l``, ahead and side of each door in the
robot's frame):

* a **passage** of a door is a frame on which the door's distance ahead of the
  robot crosses ``E`` (from more to at most ``E``) while the robot is in a
  driving mode (``centering`` / ``homing``) and the door is beside it: ``l``
  is between ``0.3 w`` and ``2 w`` on one side. Passages are what is
  *present*; driving past the same door twice is two passages;
* a detection on side ``s`` at frame ``i`` **matches** a passage of a door that
  is on side ``s`` at frame ``i`` (same lateral test) and whose distance ahead
  at frame ``i`` differs from ``E`` by at most ``match_tol_m`` (default 1.0 m),
  taking the door's passage nearest in time. Matching is one to one, best
  (smallest distance error) first;
* per side: ``detected`` = passages with a match, ``missed`` = present -
  detected, ``false`` = detections without a match (a second peak on a door
  already matched counts as false), ``success_rate`` = detected / present and
  ``precision`` = detected / (detected + false).

Odometry errors are the distances (m) between the final true position and the
final raw / corrected odometry positions (the sim starts odometry at the true
start pose).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..runlog import read_frames_csv, read_json
from .landmarks import DRIVING_MODES, SIDES, Landmark, PeakParams, landmarks_from_frames
from .odometry import (Path2D, correct_heading, load_run_odometry, write_corrected_trajectory,
                       wrap)
from .topomap import build_map, draw_map, save_png, strip_lookahead
from .view_heading import corrected_run_path

MAP_JSON = "map.json"
MAP_PNG = "map.png"
MATCHES_CSV = "landmark_matches.csv"
#: how the map corrects the odometry: the corridor-axis method (default) or the commands
ODOMETRY_METHODS = ("corridors", "commands")


# ---------------------------------------------------------------------------
# ground truth
# ---------------------------------------------------------------------------
def load_ground_truth(ground_truth: Any, run_dir: Path) -> dict[str, Any] | None:
    """Normalise ``ground_truth`` to a dict with ``landmarks`` (and maybe ``trajectory``).

    Accepts None (use ``run_dir/truth.json`` when present), a path to a
    truth.json, a dict shaped like :meth:`lowres_nav.sim.world.World.to_dict`,
    or an object with a ``to_dict()`` method (a sim ``World``).
    """
    if ground_truth is None:
        path = run_dir / "truth.json"
        if not path.is_file():
            return None
        ground_truth = path
    if isinstance(ground_truth, (str, Path)):
        ground_truth = read_json(ground_truth, "ground truth file")
    elif hasattr(ground_truth, "to_dict") and not isinstance(ground_truth, dict):
        ground_truth = ground_truth.to_dict()
    if not isinstance(ground_truth, dict) or not isinstance(ground_truth.get("landmarks"), list):
        raise InputError("ground truth needs a 'landmarks' list (each with x, y in metres)")
    return ground_truth


def _truth_landmarks(gt: dict[str, Any]) -> list[dict[str, Any]]:
    out = []
    for k, lm in enumerate(gt["landmarks"]):
        try:
            out.append({"id": lm.get("id", k), "x": float(lm["x"]), "y": float(lm["y"]),
                        "segment": lm.get("segment"), "side": lm.get("side")})
        except (KeyError, TypeError, ValueError):
            raise InputError(f"ground truth landmark {k} needs numeric x and y") from None
    return out


def _truth_path(gt: dict[str, Any], fallback: Path2D | None, n: int) -> Path2D | None:
    tr = gt.get("trajectory")
    if tr is not None:
        p = Path2D(np.asarray(tr["x"], float), np.asarray(tr["y"], float),
                   np.asarray(tr["theta"], float))
    else:
        p = fallback
    if p is None:
        return None
    if len(p) != n:
        raise InputError(f"true trajectory has {len(p)} poses but the run has {n} frames")
    return p


def door_geometry(truth: Path2D, doors: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """(ahead, lateral) of every door in the robot's true frame: arrays (frames, doors), m.

    ``lateral`` > 0: the door is on the robot's left.
    """
    if not doors:
        z = np.zeros((len(truth), 0))
        return z, z
    dx = np.array([d["x"] for d in doors])[None, :] - truth.x[:, None]
    dy = np.array([d["y"] for d in doors])[None, :] - truth.y[:, None]
    c, s = np.cos(truth.theta)[:, None], np.sin(truth.theta)[:, None]
    return c * dx + s * dy, -s * dx + c * dy


def score_landmarks(landmarks: list[Landmark], mode: np.ndarray, truth: Path2D,
                    doors: list[dict[str, Any]], *, half_width: float, lookahead_m: float,
                    match_tol_m: float = 1.0) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The per-side landmark table and the list of matches (see the module docstring)."""
    ahead, lateral = door_geometry(truth, doors)
    n = len(truth)
    driving = np.array([m in DRIVING_MODES for m in mode], dtype=bool)
    beside = (np.abs(lateral) >= 0.3 * half_width) & (np.abs(lateral) <= 2.0 * half_width)
    expected = np.abs(lateral) * (lookahead_m / half_width)  # m ahead where the strip sees it
    gap = ahead - expected
    passages: list[dict[str, Any]] = []  # door, frame, side
    if n > 1 and doors:
        cross = (gap[:-1] > 0) & (gap[1:] <= 0)
        ok = cross & beside[1:] & driving[1:, None]
        for i, j in zip(*np.nonzero(ok)):
            passages.append({"door": int(j), "index": int(i + 1),
                             "side": "left" if lateral[i + 1, j] > 0 else "right"})
    by_door: dict[int, list[int]] = {}
    for k, p in enumerate(passages):
        by_door.setdefault(p["door"], []).append(k)

    candidates = []  # (error, detection k, passage k)
    for k, lm in enumerate(landmarks):
        i = lm.index
        sign = 1.0 if lm.side == "left" else -1.0
        for j in range(len(doors)):
            if not beside[i, j] or sign * lateral[i, j] <= 0:
                continue
            err = abs(gap[i, j])
            if err > match_tol_m or j not in by_door:
                continue
            nearest = min(by_door[j], key=lambda q: abs(passages[q]["index"] - i))
            if passages[nearest]["side"] != lm.side:
                continue
            candidates.append((err, k, nearest))
    candidates.sort()
    det_match: dict[int, int] = {}
    pas_match: dict[int, int] = {}
    for err, k, q in candidates:
        if k in det_match or q in pas_match:
            continue
        det_match[k], pas_match[q] = q, k

    table: dict[str, Any] = {}
    for side in SIDES:
        present = sum(1 for p in passages if p["side"] == side)
        detected = sum(1 for q in pas_match if passages[q]["side"] == side)
        n_det = sum(1 for lm in landmarks if lm.side == side)
        false = n_det - sum(1 for k in det_match if landmarks[k].side == side)
        table[side] = {
            "present": present, "detected": detected, "false": false,
            "missed": present - detected,
            "success_rate": round(detected / present, 4) if present else None,
            "precision": round(detected / (detected + false), 4) if detected + false else None,
        }
    tot_p = table["left"]["present"] + table["right"]["present"]
    tot_d = table["left"]["detected"] + table["right"]["detected"]
    tot_f = table["left"]["false"] + table["right"]["false"]
    table["total"] = {"present": tot_p, "detected": tot_d, "false": tot_f, "missed": tot_p - tot_d,
                      "success_rate": round(tot_d / tot_p, 4) if tot_p else None,
                      "precision": round(tot_d / (tot_d + tot_f), 4) if tot_d + tot_f else None}
    table["match"] = {"lookahead_m": round(lookahead_m, 4), "tolerance_m": match_tol_m,
                      "ahead_per_lateral": round(lookahead_m / half_width, 4),
                      "lateral_m": [round(0.3 * half_width, 4), round(2.0 * half_width, 4)]}

    rows = []
    for k, lm in enumerate(landmarks):
        q = det_match.get(k)
        door = doors[passages[q]["door"]] if q is not None else None
        rows.append({"kind": "detection", "side": lm.side, "index": lm.index, "t": round(lm.t, 4),
                     "door_id": door["id"] if door else "", "result": "detected" if door else "false",
                     "ahead_m": round(float(ahead[lm.index, passages[q]["door"]]), 3) if door else "",
                     "error_m": round(float(gap[lm.index, passages[q]["door"]]), 3) if door else ""})
    for q, p in enumerate(passages):
        if q not in pas_match:
            rows.append({"kind": "passage", "side": p["side"], "index": p["index"],
                         "t": "", "door_id": doors[p["door"]]["id"], "result": "missed",
                         "ahead_m": "", "error_m": ""})
    return table, rows


def odometry_errors(raw: Path2D, corrected: Path2D, truth: Path2D) -> dict[str, Any]:
    """Final and mean position errors (m) and final heading errors (rad) of both paths."""
    out = {}
    for name, p in (("raw", raw), ("corrected", corrected)):
        out[f"{name}_final_error_m"] = round(p.final_error(truth), 4)
        out[f"{name}_mean_error_m"] = round(float(np.mean(np.hypot(p.x - truth.x, p.y - truth.y))), 4)
        out[f"{name}_final_heading_error_rad"] = round(
            float(abs(wrap(p.theta[-1] - truth.theta[-1]))), 4)
    out["true_path_length_m"] = round(truth.length(), 3)
    return out


# ---------------------------------------------------------------------------
# the run folder
# ---------------------------------------------------------------------------
def _read_frames(run_dir: Path) -> dict[str, np.ndarray]:
    path = run_dir / "frames.csv"
    if not path.is_file():
        raise InputError(f"{run_dir}: no frames.csv (not a replay, sim or run output folder)")
    try:
        frames = read_frames_csv(path)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    for key in ("t", "mode", "v", "omega", "saliency_left", "saliency_right"):
        if key not in frames:
            raise InputError(f"{path}: no column {key!r}; was it written by lowres-nav?")
    if len(frames["t"]) == 0:
        raise InputError(f"{path}: no frames")
    return frames


def _strip_fraction(run_dir: Path) -> float:
    try:
        cfg = json.loads((run_dir / "summary.json").read_text(encoding="utf-8")).get("config", {})
        return float(cfg.get("strip_fraction", 1.0 / 6.0))
    except (OSError, ValueError, AttributeError, TypeError):
        return 1.0 / 6.0


def _write_matches(path: Path, rows: list[dict[str, Any]]) -> None:
    rows = sorted(rows, key=lambda r: (r["index"], r["kind"]))
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, ("kind", "side", "index", "t", "door_id", "result", "ahead_m",
                                "error_m"))
        w.writeheader()
        w.writerows(rows)


def make_map(run_dir: str | Path, out_dir: str | Path | None = None, *, ground_truth: Any = None,
             corridor_half_width: float = 1.0, lookahead_m: float | None = None,
             hfov_deg: float = 64.0, params: PeakParams | None = None,
             match_tol_m: float = 1.0, fill_trajectory: bool = True,
             odometry: str = "corridors", tilt_deg: float | None = None,
             camera: dict | None = None) -> dict[str, Any]:
    """Build ``map.json`` and ``map.png`` of a run folder into ``out_dir`` (default the run folder).

    ``odometry``: ``corridors`` (:func:`~lowres_nav.mapping.odometry.correct_heading_axes`,
    the default; its first axis seen in the folder's recorded frames when it has them, see
    :func:`~lowres_nav.mapping.view_heading.corrected_run_path`, with the camera's
    ``hfov_deg`` and upward ``tilt_deg``, the tilt and the lens read from summary.json when
    not given, or from ``camera``, an entry like summary.json's)
    or ``commands`` (:func:`~lowres_nav.mapping.odometry.correct_heading`).

    Returns the dict to merge into summary.json: ``map`` (files and counts),
    and with ground truth ``landmarks`` (per-side table) and ``odometry``
    (raw and corrected errors). Raises :class:`InputError` when the folder
    has no frames.csv or no odometry.
    """
    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run_dir
    out.mkdir(parents=True, exist_ok=True)
    params = params if params is not None else PeakParams()
    frames = _read_frames(run_dir)
    t, mode = frames["t"], frames["mode"]
    if np.any(np.diff(t) < 0):
        raise InputError(f"{run_dir / 'frames.csv'}: frame times go backwards")
    landmarks = landmarks_from_frames(frames, params)
    odo = load_run_odometry(run_dir, t)
    if odometry == "corridors":
        corrected = corrected_run_path(run_dir, t, mode, odo.raw, hfov_deg=hfov_deg,
                                       tilt_deg=tilt_deg, camera=camera,
                                       vp_col=frames.get("wall_vp_col"))
    elif odometry == "commands":
        corrected = correct_heading(t, mode, frames["omega"], odo.raw)
    else:
        raise InputError(f"odometry correction must be one of {', '.join(ODOMETRY_METHODS)}, "
                         f"got {odometry!r}")
    look = (float(lookahead_m) if lookahead_m is not None else
            strip_lookahead(corridor_half_width, hfov_deg, _strip_fraction(run_dir)))
    gt = load_ground_truth(ground_truth, run_dir)
    title = f"{run_dir.resolve().name}: {len(landmarks)} landmarks"
    tmap = build_map(t, mode, corrected, odo.raw, landmarks, corridor_half_width=corridor_half_width,
                     lookahead_m=look, meta={"title": title, "odometry_source": odo.source,
                                             "odometry_correction": odometry,
                                             "peak_params": params.as_dict(),
                                             "hfov_deg": hfov_deg})
    tmap.save(out / MAP_JSON)
    save_png(draw_map(tmap), out / MAP_PNG)
    filled = write_corrected_trajectory(run_dir, corrected) if fill_trajectory else False
    result: dict[str, Any] = {"map": {
        "ok": True, "json": MAP_JSON, "png": MAP_PNG, "odometry_source": odo.source,
        "odometry_correction": odometry,
        "nodes": len(tmap.nodes), "links": len(tmap.links), "cells": len(tmap.cells),
        "junctions": len(tmap.junctions()),
        "landmarks_left": len(tmap.landmarks("left")), "landmarks_right": len(tmap.landmarks("right")),
        "path_length_m": tmap.meta["path_length_m"], "lookahead_m": round(look, 4),
        "corridor_half_width_m": corridor_half_width, "trajectory_corrected": filled}}
    if gt is not None:
        truth = _truth_path(gt, odo.truth, len(t))
        if truth is not None:
            table, rows = score_landmarks(landmarks, mode, truth, _truth_landmarks(gt),
                                          half_width=corridor_half_width, lookahead_m=look,
                                          match_tol_m=match_tol_m)
            _write_matches(out / MATCHES_CSV, rows)
            table["matches_csv"] = MATCHES_CSV
            result["landmarks"] = table
            result["odometry"] = odometry_errors(odo.raw, corrected, truth)
    return result


def finish_run(run_dir: str | Path, *, ground_truth: Any = None,
               corridor_half_width: float = 1.0, lookahead_m: float | None = None,
               hfov_deg: float = 64.0, tilt_deg: float | None = None,
               camera: dict | None = None) -> dict[str, Any]:
    """Build map.json / map.png in ``run_dir`` at the end of a run; the dict for summary.json.

    Call it after frames.csv and trajectory.csv / odometry.csv are complete
    (flushed or closed) and before writing summary.json. ``ground_truth``: the
    sim's ``World`` (or its ``to_dict()``, or a truth.json path); the true
    trajectory is read from ``run_dir/trajectory.csv``. Never raises for bad
    or missing run data: the returned ``map`` entry then has ``ok: False`` and
    an ``error`` line (e.g. a run without odometry).
    """
    try:
        return make_map(run_dir, ground_truth=ground_truth, corridor_half_width=corridor_half_width,
                        lookahead_m=lookahead_m, hfov_deg=hfov_deg, tilt_deg=tilt_deg,
                        camera=camera)
    except InputError as exc:
        return {"map": {"ok": False, "error": str(exc)}}
