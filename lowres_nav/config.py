"""All thresholds, gains and limits of the navigator, in one frozen dataclass.

Load from TOML with :func:`load_config`; keys may stand at the top level or in
a ``[navigator]`` table. A ``[drive]`` table in the same file (wheel base,
radius, limits: :class:`firmware_bridge.kinematics.DriveConfig`) is left to
:func:`firmware_bridge.kinematics.load_drive_config`. An unknown key or a bad value raises
:class:`~lowres_nav.errors.ConfigError` naming the key. The README's
configuration reference explains how each default was chosen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from .errors import ConfigError


@dataclass(frozen=True, slots=True)
class NavigatorConfig:
    """Navigator parameters. Units are in each field's comment."""

    # camera
    frame_rate_hz: float = 30.0  # nominal camera rate, Hz (used until t gives real intervals)
    camera_hfov_deg: float = 64.0  # the camera's horizontal field of view, deg (set yours)
    # ceiling lights
    light_detector: str = "peak"  # "peak" (compact bright peaks) or "threshold" (the 2008 test)
    light_threshold: int = 230  # grey level at which a top-triangle pixel is a light in any case
    light_contrast: float = 30.0  # grey levels a peak stands above its local background
    light_ratio: float = 1.5  # ... and how many times brighter than that background it is
    light_ceiling_ratio: float = 1.6  # ... and than the median of the top triangle
    light_spread: float = 60.0  # grey levels below the brightest light still counted
    light_background_px: int = 5  # side of the square of the local background (opening), px
    light_streak_rows: int = 3  # a candidate whose this many pixels below stay bright is wall
    light_streak_mid: float = 0.5  # ... brighter than this far from the ceiling up to it (0-1)
    light_ceiling_quantile: float = 0.25  # the ceiling's level: this quantile of the top triangle
    light_outward_px: int = 3  # a candidate with wall 2..this many px outwards of it is wall
    light_min_pixels: int = 1  # light pixels needed to say "lights visible"
    light_apex: str = "foe"  # top triangle's apex: "foe" (the vanishing row seen) or "centre"
    light_apex_max_px: int = 8  # ... at most this many px below the centre
    reject_low_bright: bool = True  # bright columns reaching below the image centre are not lights
    lights_lost_frames: int = 4  # frames without lights before centering -> homing
    lights_found_frames: int = 3  # frames with lights before homing -> centering
    lights_found_col_px: float = 8.0  # |light column - centre| for lights to end homing, px
    light_smoothing: float = 0.5  # EMA weight of the newest light column (1 = no smoothing)
    # driving
    v_cruise: float = 0.4  # m/s while centering
    v_homing: float = 0.3  # m/s while homing
    k_center: float = 0.05  # rad/s per pixel of light-column offset (omega = -k (l - 15.5))
    k_homing: float = 0.15  # rad/s per pixel of homing shift (omega = k d)
    homing_width: float = 0.5  # central fraction of the columns compared for the homing shift
    homing_smoothing: float = 0.3  # EMA weight of the newest homing shift
    homing_max_turn_rad: float = 0.2  # rad: homing may not steer further than this from home
    homing_heading_gain: float = 0.0  # 1/s: homing also steers back to the corridor's heading by the commanded turns (0: off)
    homing_vp_gain: float = 0.0  # 1/s: homing steers back to the corridor axis seen in the frame's axis-parallel edges (edge_heading.py; 0: off, event frames only)
    homing_vp_window_s: float = 1.5  # s: that heading is the median of the sightings of this long, each carried to now by the commanded turns since
    homing_vp_max_rad: float = 0.35  # rad: sightings further off than this are not used
    homing_vp_min_seen: int = 5  # sightings in the window before the seen heading is used
    homing_vp_min_grad: float = 40.0  # grey levels per px: the weakest gradient edge_heading takes as an edge
    start_entropy_bits: float = 0.0  # bits: the very first view without lights is "not a corridor" below this (0: entropy_high)
    centre_vp_max_rad: float = 0.0  # rad: centring never turns the robot further off the axis seen in the edges than this (0: off; needs homing_vp_gain > 0)
    homing_axis_memory_s: float = 0.0  # s: that heading: 0 = the mean commanded heading of the lights-ahead frames; > 0 = their heading forgotten over this time constant and carried on at the rate it was changing (a wheel bias's steady correction)
    corridor_max_turn_rad: float = 0.35  # rad: centering/homing may not steer further from the corridor's settled heading (0: off)
    corridor_settle_omega: float = 0.05  # rad/s: |centring command| under which the line-up counts as over
    corridor_settle_s: float = 1.0  # s in a row under corridor_settle_omega that settle the heading, from min_corridor_s on (0: at min_corridor_s)
    corridor_settle_max_s: float = 5.0  # s after min_corridor_s at which the heading counts as settled anyway
    corridor_turn_memory_s: float = 15.0  # s: time constant over which that budget forgets old turns (leaky sum; 0: never)
    wall_centre_gain_px: float = 10.0  # px of target column per unit of the floor-wall lines' lateral offset (fraction of the half width): centring steers on the walls' vanishing column plus this (0: off, centre on the lights)
    wall_smoothing: float = 0.3  # EMA weight of the newest floor-wall sighting (offset and vanishing column)
    wall_min_frames: int = 5  # sightings in this corridor before centring steers on them
    wall_hold_frames: int = 10  # frames without a sighting after which centring goes back to the lights
    wall_lost_hold_s: float = 8.0  # s: ... but holds course (omega 0) for this long after the walls last steered
    wall_event_activity_s: float = 0.0  # s: > 0 (event frames): the floor-wall lines are fitted to the running mean of the event frames' activity over this time constant (corridor_offset_events), and wall centring runs with homing_vp_gain > 0 too (0: the camera's, corridor_offset on the frame)
    wall_event_max_rad: float = 0.0  # rad: > 0 (with wall_event_activity_s > 0): the walls' heading is the heading hold's (commanded turns since the corridor's axis was last seen), their lines are fitted through its vanishing point, and a sighting counts only while that heading and the turn commanded over the activity's time constant are within this (0: the lines' own vanishing point)
    wall_event_lean: float = 0.0  # fraction of the half width per rad: ... the offset read facing phi off the axis is corrected by + this x phi (the activity's boundary leans away from the side faced)
    wall_event_jump: float = 0.0  # fraction of the half width: ... a sighting this far from the smoothed offset is dropped (an opening on one side), unless wall_hold_frames in a row are (0: off)
    wall_event_turn_min_rad: float = 0.0  # rad: > 0 (with wall_event_max_rad > 0): a turn search begun with the floor-wall lines seen in the corridor's last wall_event_activity_s accepts no new corridor before this much turn (the robot stopped facing the axis, so the corridors of a right-angle plan lie near a quarter turn or more; crossings seed 0 took a dead end's lights at 0.93 rad; 0: turn_min_rad alone)
    wall_event_light_check: bool = False  # with wall_event_max_rad > 0 (event frames): an end or obstacle from the TTC ratio with ceiling lights in view is checked by the end_check_m drive (and may be cancelled) whatever the view's texture (a light is in view only > ~3 m ahead; textureless seed 1)
    wall_event_rate_max: float = 0.0  # rad/s: > 0 (with wall_event_max_rad > 0): the heading hold's axis is carried on at most at this rate (a wheel bias's correction, a few mrad/s; the rate learned from centring's commands read 0.02 the wrong way in museum and drove homing into the side wall; 0: unbounded)
    wall_event_budget_offset: float = 0.25  # fraction of the half width: with wall_event_activity_s > 0, the corridor's turn budget does not block the walls steering the robot back toward the centre line from at least this offset
    omega_max: float = 0.8  # |omega| limit while driving, rad/s
    # corridor end and walls
    ttc_method: str = "foe"  # "foe" (FOE estimated, exposure-compensated) or "axis" (2008)
    ttc_region: float = 0.5  # foe: central fraction of the width and height the TTC is taken on
    ttc_baseline_frames: int = 4  # foe: frames between the two images compared (1 = consecutive)
    ttc_window: int = 15  # frames in the TTC median filter
    end_rule: str = "relative"  # "relative" (TTC against the corridor's own) or "absolute" (2008)
    jeffrey_end: float = 1.2  # nats: divergence to home that marks a changed view
    end_ttc_ratio: float = 0.35  # relative: filtered TTC / corridor TTC at or below this for
    end_confirm_frames: int = 12  # ... this many frames in a row = end of corridor
    end_approach_m: float = 0.6  # relative: after an end seen from afar, drive on this far, m
    collision_ttc_ratio: float = 0.2  # relative: ... at or below this = obstacle ahead
    obstacle_confirm_frames: int = 1  # relative: ... this many frames in a row (the safety TTC stops at once)
    end_check_m: float = 0.0  # m: relative: an end or obstacle from the TTC ratio is checked over this straight drive before the robot stops (0: off; event frames)
    end_check_ratio: float = 0.5  # ... and cancelled when the filtered TTC is back at this fraction of the corridor's or above (median of the check's second half) ...
    end_check_texture: float = 0.09  # ... and the view's texture (1/px) is at least this (not a wall close ahead)
    end_check_lit_m: float = 0.0  # m: with wall_event_light_check: the check's end_check_m counts from the last frame with ceiling lights in view, for at most this far in all; on those frames the TTC ratio need only be above collision_ttc_ratio, and a check that saw lights judges the view clear (a light passing overhead holds the event TTC at 0.4-0.6 of the corridor's; a light is in view only > ~3 m ahead) (0: off)
    end_wall_texture: float = 0.0  # 1/px: relative: a view of at most this texture with a filtered TTC at most end_wall_ratio of the corridor's for end_confirm_frames = end of corridor (0: off; event frames)
    end_wall_ratio: float = 0.5
    corridor_ttc_every: int = 10  # frames between samples of the corridor's own TTC
    corridor_ttc_samples: int = 60  # samples whose median is the corridor's TTC (20 s at 30 Hz)
    corridor_ttc_skip_s: float = 0.0  # s of driving in a corridor before its TTC is sampled
    corridor_ttc_min_samples: int = 3  # samples before their median is the corridor's TTC
    safety_ttc_s: float = 1.0  # s: relative: filtered TTC at or below this = obstacle, always
    end_ttc_s: float = 3.0  # s: absolute: filtered TTC at or below this (with jeffrey_end) = end
    collision_ttc_s: float = 1.5  # s: absolute: filtered TTC at or below this = obstacle ahead
    blank_texture: float = 0.04  # 1/px: texture at or below this = a blank view (wall) ahead
    min_corridor_s: float = 2.0  # s of driving in a corridor before an end can be declared
    entropy_window: int = 30  # frames of entropy history for the drop test
    entropy_drop_bits: float = 1.5  # bits below the recent median = sharp drop = wall ahead
    entropy_wall_bits: float = 1.0  # bits: entropy this low means a blank view, stop
    stop_frames: int = 8  # frames standing still after an end/wall before turning
    # turning
    turn_omega: float = 0.7  # rad/s while searching
    turn_first: str = "left"  # "left" or "right": first search direction at a corridor end
    turn_search_rad: float = 2.1  # rad searched on each side before giving up (~120 deg)
    #: no corridor found on either side at the end of a driven corridor: "back" turns round
    #: into the corridor it came from; "richest" (the 2008 method) heads for the richest view
    turn_fallback: str = "back"
    turn_min_rad: float = 0.9  # rad turned before a new corridor may be accepted (~52 deg)
    entropy_high: float = 4.5  # bits a new corridor view must reach
    turn_accept_col_px: float = 5.0  # |light column - centre| to accept lights while turning, px
    turn_accept_frames: int = 2  # consecutive frames satisfying the acceptance test
    # landmark saliency (left and right strips)
    strip_fraction: float = 1.0 / 6.0  # width of each side strip as a fraction of the image
    grad_bins: int = 32  # bins of the gradient-magnitude histogram
    grad_bin_width: int = 4  # grey levels per pixel per bin
    saliency_sigma_x: float = 0.35  # width of the joint density along normalised X
    saliency_sigma_y: float = 0.35  # width of the joint density along normalised Y
    saliency_y_scale: float = 1.0  # nats of strip divergence mapped to Y = 1
    # implementation
    kernel: str = "auto"  # percepts: "numba" (fused compiled kernel), "numpy", "auto" (numba if installed)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            _check_field(f.name, value)
        if self.corridor_ttc_min_samples > self.corridor_ttc_samples:
            raise ConfigError("config key 'corridor_ttc_min_samples' must be at most "
                              f"corridor_ttc_samples ({self.corridor_ttc_samples}), got "
                              f"{self.corridor_ttc_min_samples!r}")

    @property
    def frame_dt(self) -> float:
        """Nominal frame interval, s."""
        return 1.0 / self.frame_rate_hz

    @property
    def px_scale(self) -> float:
        """Working-image pixels per pixel of the 64 deg lens the px thresholds and gains were
        tuned with (1 for 64 deg; 0.55 for a 116 deg lens, whose pixel spans 1.8 times
        the angle). Thresholds in px are multiplied by it, gains per px divided by it."""
        return 64.0 / self.camera_hfov_deg

    def peak_light_params(self) -> dict:
        """The peak-light detector's settings, as :func:`lowres_nav.metrics.peak_lights`
        takes them (keyword arguments)."""
        return {"threshold": self.light_threshold, "contrast": self.light_contrast,
                "ratio": self.light_ratio, "ceiling_ratio": self.light_ceiling_ratio,
                "spread": self.light_spread, "background_px": self.light_background_px,
                "reject_low": self.reject_low_bright, "streak_rows": self.light_streak_rows,
                "streak_mid": self.light_streak_mid,
                "ceiling_quantile": self.light_ceiling_quantile,
                "outward_px": self.light_outward_px}

    def replace(self, **changes: Any) -> "NavigatorConfig":
        """A copy with some fields changed (validated)."""
        unknown = set(changes) - set(config_keys())
        if unknown:
            raise ConfigError(_unknown_msg(sorted(unknown)[0]))
        return replace(self, **changes)


_INT_FIELDS = {"light_threshold", "light_min_pixels", "light_background_px", "light_streak_rows",
               "light_apex_max_px", "lights_lost_frames", "lights_found_frames",
               "ttc_window", "entropy_window", "stop_frames", "turn_accept_frames", "grad_bins",
               "grad_bin_width", "corridor_ttc_every", "corridor_ttc_samples",
               "ttc_baseline_frames", "end_confirm_frames", "wall_min_frames", "wall_hold_frames", "obstacle_confirm_frames", "light_outward_px",
               "corridor_ttc_min_samples"}
_BOOL_FIELDS = {"reject_low_bright", "wall_event_light_check"}
_CHOICE_FIELDS = {"turn_first": ("left", "right"), "light_detector": ("peak", "threshold"),
                  "turn_fallback": ("back", "richest"),
                  "ttc_method": ("foe", "axis"), "end_rule": ("relative", "absolute"),
                  "light_apex": ("foe", "centre"), "kernel": ("auto", "numba", "numpy")}
_FRACTION_FIELDS = {"light_smoothing", "wall_smoothing", "strip_fraction", "homing_width", "homing_smoothing",
                    "ttc_region", "light_streak_mid", "light_ceiling_quantile",
                    "end_ttc_ratio", "collision_ttc_ratio"}
_NONNEG_FIELDS = {"wall_centre_gain_px", "wall_event_activity_s", "wall_event_max_rad", "wall_event_lean", "wall_event_jump", "wall_event_turn_min_rad", "wall_event_rate_max", "wall_event_budget_offset", "wall_lost_hold_s", "wall_min_frames", "wall_hold_frames", "corridor_ttc_skip_s", "corridor_max_turn_rad", "corridor_settle_omega", "corridor_settle_s", "corridor_settle_max_s", "corridor_turn_memory_s", "homing_heading_gain", "homing_axis_memory_s", "homing_vp_gain", "homing_vp_window_s", "homing_vp_max_rad", "homing_vp_min_seen", "homing_vp_min_grad", "end_check_m", "end_check_ratio", "end_check_texture", "end_check_lit_m", "end_wall_texture", "end_wall_ratio", "start_entropy_bits", "centre_vp_max_rad", "k_center", "k_homing", "min_corridor_s", "entropy_wall_bits", "stop_frames",
                  "v_homing", "collision_ttc_s", "light_contrast", "light_spread",
                  "blank_texture", "safety_ttc_s", "end_approach_m", "light_streak_rows",
                  "light_apex_max_px", "light_outward_px"}


def _check_field(name: str, value: Any) -> None:
    if name in _BOOL_FIELDS:
        if not isinstance(value, bool):
            raise ConfigError(f"config key {name!r} must be true or false, got {value!r}")
        return
    if name in _CHOICE_FIELDS:
        if value not in _CHOICE_FIELDS[name]:
            choices = " or ".join(f'"{c}"' for c in _CHOICE_FIELDS[name])
            raise ConfigError(f"config key {name!r} must be {choices}, got {value!r}")
        return
    if name in _INT_FIELDS:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"config key {name!r} must be an integer, got {value!r}")
    elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"config key {name!r} must be a finite number, got {value!r}")
    if name in _FRACTION_FIELDS:
        if not 0.0 < value <= 1.0:
            raise ConfigError(f"config key {name!r} must be in (0, 1], got {value!r}")
    elif name in _NONNEG_FIELDS:
        if value < 0:
            raise ConfigError(f"config key {name!r} must be >= 0, got {value!r}")
    elif value <= 0:
        raise ConfigError(f"config key {name!r} must be > 0, got {value!r}")
    if name == "light_threshold" and value > 255:
        raise ConfigError(f"config key 'light_threshold' must be a grey level 1-255, got {value!r}")
    if name == "light_background_px" and not 3 <= value <= 15:
        raise ConfigError(f"config key 'light_background_px' must be 3-15 px, got {value!r}")
    if name in ("light_ratio", "light_ceiling_ratio") and value < 1.0:
        raise ConfigError(f"config key {name!r} must be >= 1, got {value!r}")
    if name == "camera_hfov_deg" and not 20.0 <= value <= 200.0:
        raise ConfigError(f"config key 'camera_hfov_deg' must be 20-200 deg, got {value!r}")
    if name == "ttc_baseline_frames" and value > 30:
        raise ConfigError(f"config key 'ttc_baseline_frames' must be 1-30 frames, got {value!r}")
    if name == "ttc_window" and value > 255:
        raise ConfigError(f"config key 'ttc_window' must be <= 255 frames, got {value!r}")


def config_keys() -> tuple[str, ...]:
    return tuple(f.name for f in fields(NavigatorConfig))


def _unknown_msg(key: str) -> str:
    return f"unknown config key {key!r}; valid keys: {', '.join(config_keys())}"


def config_from_mapping(data: dict[str, Any], source: str = "config") -> NavigatorConfig:
    """Build a config from a dict (e.g. parsed TOML), rejecting unknown keys."""
    data = {k: v for k, v in data.items() if not (k == "drive" and isinstance(v, dict))}
    # a [drive] table (robot geometry and limits) is read by firmware_bridge, not here
    if "navigator" in data and isinstance(data["navigator"], dict):
        extra = [k for k in data if k != "navigator"]
        if extra:
            raise ConfigError(f"{source}: unknown config key {extra[0]!r} beside [navigator]")
        data = data["navigator"]
    for key in data:
        if key not in config_keys():
            raise ConfigError(f"{source}: {_unknown_msg(key)}")
    values = dict(data)
    for key, value in values.items():
        # TOML writes 30 for 30.0: accept ints where floats are expected
        default = getattr(NavigatorConfig(), key)
        if isinstance(default, float) and type(value) is int:
            values[key] = float(value)
    try:
        return NavigatorConfig(**values)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def load_config(path: str | Path) -> NavigatorConfig:
    """Read a TOML file into a :class:`NavigatorConfig` (missing keys keep defaults)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {path}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read config file {path}: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    return config_from_mapping(data, str(path))


def dump_config(config: NavigatorConfig) -> str:
    """The config as TOML text (round-trips through :func:`load_config`)."""
    lines = ["[navigator]"]
    for f in fields(config):
        value = getattr(config, f.name)
        if isinstance(value, bool):
            lines.append(f"{f.name} = {'true' if value else 'false'}")
        elif isinstance(value, str):
            lines.append(f'{f.name} = "{value}"')
        else:
            lines.append(f"{f.name} = {value!r}")
    return "\n".join(lines) + "\n"
