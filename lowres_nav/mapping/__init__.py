"""Landmarks, heading-corrected odometry and the topo-geometric map.

The per-frame landmark percept (strip saliency) lives with the other percepts
in :mod:`lowres_nav.saliency`; this package works on finished run logs.
:func:`finish_run` loads the map code on use, so importing the package is cheap.
"""

from __future__ import annotations

from typing import Any

__all__ = ["finish_run"]


def finish_run(run_dir, *, ground_truth: Any = None, corridor_half_width: float = 1.0,
               lookahead_m: float | None = None, hfov_deg: float = 64.0,
               tilt_deg: float | None = None, camera: dict | None = None) -> dict:
    """Build map.json and map.png in ``run_dir``; return the dict to merge into summary.json.

    See :func:`lowres_nav.mapping.evaluate.finish_run`. With ground truth (the
    sim's ``World``, its ``to_dict()`` or a truth.json path) the dict also
    holds ``landmarks`` (``left`` / ``right``: present, detected, false,
    missed, success_rate, precision) and ``odometry`` (``raw_final_error_m``,
    ``corrected_final_error_m``, ...). ``corridor_half_width`` in metres;
    ``lookahead_m`` / ``hfov_deg`` as for :func:`~lowres_nav.mapping.evaluate.make_map`
    (the simulator passes its camera's, and its upward ``tilt_deg`` for the first corridor's
    axis seen in the frames of a ``--record`` run, and its ``camera`` summary entry for
    the lens, since summary.json is written after this).
    """
    from .evaluate import finish_run as _finish_run

    return _finish_run(run_dir, ground_truth=ground_truth, corridor_half_width=corridor_half_width,
                       lookahead_m=lookahead_m, hfov_deg=hfov_deg, tilt_deg=tilt_deg,
                       camera=camera)
