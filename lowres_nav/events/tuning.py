"""The navigator's settings for event frames (chosen by measurement, docs/events.md).

Event frames are noisier than camera frames where the end-of-corridor tests look: the
time to contact from two consecutive event frames scatters more (the integrated frame
also decays between them), and the histogram of an event frame moves further from the
home frame's while the robot merely drives on. With the camera's thresholds the
navigator declares false corridor ends (the suite: 3 false ends in `dim`, 3 in
`side-lights` over two seeds). A stricter end test -- a filtered TTC at most 0.35 of the
corridor's own (0.45 for the camera) with a divergence of 1.5 nats (1.2), or 0.2 of it
alone (0.3) -- removes them; the safety stop (TTC <= 1 s) and the close-wall end are
unchanged.

Phases 4 and 5 switch on more rules for event frames only (homing that holds the
corridor's heading, the corridor TTC sampled later and longer, a tight leaky turn budget,
turns accepted after 8 centred frames, a shorter end approach);
see :data:`EVENT_BASE_OVERRIDES` and docs/events.md. Phase 6 adds: homing ends only on
lights within 3 px of the centre for 10 frames (stray single-cell "lights" on ceiling edges
and end-wall corners), the obstacle ratio held 6 frames, homing's own steering capped at
0.1 rad, and a heading hold that passes that cap and carries a wheel-bias correction on.
Phase 9: an end or obstacle from the TTC ratio is checked by a 0.25 m drive before the
robot stops, and cancelled when the TTC has recovered before a textured view. Rounds
10-12 and session 9 (:data:`EVENT_WALL_OVERRIDES`, the default since session 9): centring
and homing steer on the floor-wall lines fitted to the frames' activity.

:func:`event_navigator_config` is what ``sim --sensor events`` and ``replay`` of an event
recording use when no ``--config`` is given; a given config is used as it is.
"""

from __future__ import annotations

from dataclasses import replace

from ..config import NavigatorConfig

#: NavigatorConfig fields that differ for event frames, and their values (docs/events.md,
#: phases 4 and 5): the stricter end ratio; homing that also holds the corridor's heading by the
#: commanded turns (the event frames' homing shift has the right sign 84 % of the time,
#: the camera's 99 %); no corridor TTC samples in a corridor's first 3 s (leaving the
#: pre-roll or a turn they read 2-3 times the corridor's own), one a second (the filtered
#: TTC of event frames runs high or low for a second at a time) and ten of them before
#: their median is the corridor's TTC
#: phases 1-9: the rules without the floor-wall lines (``event_navigator_config(walls=False)``,
#: configs/events-nowalls.toml)
EVENT_BASE_OVERRIDES = {
    "end_ttc_ratio": 0.25, "homing_heading_gain": 0.5,
    "corridor_ttc_skip_s": 3.0, "corridor_ttc_min_samples": 10, "corridor_ttc_every": 30,
    # phase 5: the corridor's turn budget, tight and leaky: centring on the next
    # corridor's lights through the opening ahead is blocked after 0.15 rad (loop: 0.31
    # rad and a collision with the camera's 0.35), while the slow correction of a wheel
    # bias is forgotten over 5 s (a plain 0.15 rad sum clamped it: crossings and straight
    # drove into a side wall)
    "corridor_max_turn_rad": 0.15, "corridor_turn_memory_s": 5.0,
    # a turn is accepted once lights stay centred 8 frames: on the camera's 2 it was taken
    # at the window's edge, 65-68 deg into a left turn, and the robot drove into the corner
    "turn_accept_frames": 8,
    # ends on event frames come later than the camera's 1-2.4 m (0.4-3.1 m, 15 of 18 within
    # 1.5 m): drive 0.2 m on, not 0.6 (night seed 1, declared 0.51 m out, met the wall). The obstacle ratio stays the
    # camera's 0.2: at 0.12 ends came 0.35-0.6 m out and three of eight runs met the wall
    "end_approach_m": 0.2,
    # phase 6: lights that end homing must stay within 3 px of the centre (the camera's 8)
    # for 10 frames (the camera's 3): after the last ceiling light, and in no-lights all
    # along, event frames show single-pixel "lights" on the ceiling's edges and the end
    # wall's top corners 3.6-6 px out, for a few frames at a time (no-lights, straight)
    "lights_found_col_px": 3.0, "lights_found_frames": 10,
    # ... the obstacle ratio must hold for 6 frames, not one
    "obstacle_confirm_frames": 6,
    # ... and homing's own steering is capped at 0.1 rad from the home view (the camera's
    # 0.2): its shift is wrong-signed a sixth of the time and drifted the heading 0.26 rad
    # after the last light (clinic seed 0); the heading hold passes the cap (navigator.py)
    "homing_max_turn_rad": 0.1,
    # ... and the heading hold returns to the heading the lights were last followed on,
    # carried on at the rate of the commands that kept it (a wheel bias), not to the mean
    # heading of the whole corridor (distractor, dim, clinic seed 2: into a side wall)
    "homing_axis_memory_s": 3.0,
    # phase 7: homing steers back to the corridor's axis seen in the event frame's
    # axis-parallel edges (edge_heading.py), where it is seen; the commanded-heading
    # hold only where it is not
    "homing_vp_gain": 0.8,
    # ... and centring never turns the robot more than 0.12 rad off that axis: a stray
    # "light" near the centre after the last real one swung it 0.2 rad (loop seed 2,
    # straight seed 1) before homing took over again
    "centre_vp_max_rad": 0.12,
    # ... and homing no longer steers by its shift against the home view (wrong-signed a
    # sixth of the time; on the approach to an end wall, where no axis is seen, it drove
    # loop seed 2 and straight seed 1 0.3 rad off into the side wall): homing is the
    # heading hold, whose axis the seen edges keep true
    "k_homing": 0.0,
    # phase 8: edge_heading takes gradients down to 15 grey levels per px as edges (the
    # camera-era 40 left no-lights' faint ceiling edges unseen on 96 % of its frames: after
    # a false end the robot homed back 20 s with no sighting, a wheel bias took it 0.27 rad
    # off into the side wall, seed 2)
    "homing_vp_min_grad": 15.0,
    # ... and sightings further than 0.25 rad off are dropped (0.35 before): over ten traced
    # runs (1926 sightings at 15 grey levels per px) 91 % of those between 0.25 and 0.35 rad
    # were more than 0.1 rad wrong (a side opening's or an end wall's edges), 5 % of those
    # within 0.1; the robot was more than 0.2 rad off in 3 % of the frames. mixed-lights seed
    # 0 followed them 0.13 rad off toward its junction's opening and met the corner
    "homing_vp_max_rad": 0.25,
    # ... the first view without lights is "not a corridor" only below 4.2 bits (the
    # camera's 4.5): office's downlit first event frames have 4.31-4.61 bits, a wall's
    # 3.86-3.97 (facing-wall); office seed 1 lost 29 s turning at its start
    "start_entropy_bits": 4.2,
    # phase 9: an end or obstacle from the TTC ratio is checked over 0.25 m of straight
    # driving: cancelled if the filtered TTC is back at half the corridor's and the view's
    # texture is not a near wall's (false ends 5-9 m out, whose dip recovers: distractor,
    # glass-door; crossings seed 2 met a wall after a late end)
    "end_check_m": 0.25, "end_check_ratio": 0.5, "end_check_texture": 0.09,
    # ... and a view of a near wall's texture (at most 0.06 per px) with a filtered TTC at
    # most half the corridor's for 12 frames is an end (crossings seed 2: a TTC that never
    # fell far enough before the start wall); over the 63 runs of the suite it held only
    # within 0.65-1.05 m of a wall
    "end_wall_texture": 0.06, "end_wall_ratio": 0.5,
}

#: RepeatConfig fields that differ when an ``events`` route is repeated (docs/events.md,
#: "Teach and repeat on events"): the (yaw, lateral) filter reads a keyframe's image yaw as
#: parallax with the camera frames' gain (0.29 rad/m); on event frames, after a turn in
#: place, it explained a growing heading error as a lateral offset and steered the robot
#: 0.2-0.3 m off the path (l-turn, ATE 0.047 and 0.085 m); without it the same routes
#: repeat with 0.014 and 0.018 m. ``sim --repeat`` and the repeat suite use this unless
#: ``--corrections`` is given.
EVENT_REPEAT_OVERRIDES = {"lateral_correction": False}

#: rounds 10-11 (docs/events.md): centring (and homing while they are seen) steers on the
#: floor-wall lines fitted to the event frames' activity over 1 s, without the camera's
#: 8 s hold of course once they are lost (campus seed 1 held 0.18 rad off into a wall).
#: Round 11: the walls' heading is the heading hold's (commanded turns since the axis was
#: last seen; the lines' own vanishing column, where no edges are seen, only teaches that
#: axis while centring), the lines are fitted through its vanishing point, and a sighting
#: counts only within 0.08 rad of the axis with no more turn than that commanded over the
#: activity's second (the boundary leans 0.2-0.4 of the half width at 0.1 rad, open loop),
#: corrected by 2.0 half widths per rad of heading, and within 0.5 of the smoothed offset.
#: Opt-in at first (over the suite it fixed offset-row and mixed-lights but lost crossings
#: seed 0, docs/events.md).
#: Round 12: a turn search begun with the lines seen accepts no corridor before 1.2 rad
#: (crossings seed 0 took a dead end's lights at 0.93; every true corridor of the walls-on
#: suite was accepted at 1.33 rad or more), and an end from the TTC with lights in view is
#: checked whatever the texture (textureless seed 1 stopped 7.4 m short at blank walls)
#: Session 9: the heading hold's axis is carried on at most at 0.005 rad/s (a wheel bias's
#: correction; the rate learned from centring's commands read -0.019 in museum and homing
#: turned into the side wall); with it every world of the suite passed walls on, and the
#: walls are in the default event settings (:data:`EVENT_FRAME_OVERRIDES`)
EVENT_WALL_OVERRIDES = {"wall_event_activity_s": 1.0, "wall_lost_hold_s": 0.0,
                        "wall_event_max_rad": 0.08, "wall_event_lean": 2.0,
                        "wall_event_jump": 0.5, "wall_event_turn_min_rad": 1.2,
                        "wall_event_light_check": True, "wall_event_rate_max": 0.005,
                        "end_check_lit_m": 1.0}


#: the default event-frame settings: phases 1-9 and the floor-wall lines
EVENT_FRAME_OVERRIDES = {**EVENT_BASE_OVERRIDES, **EVENT_WALL_OVERRIDES}


def event_navigator_config(base: NavigatorConfig | None = None, walls: bool = True
                           ) -> NavigatorConfig:
    """``base`` (default: the defaults) with :data:`EVENT_FRAME_OVERRIDES` applied (with
    ``walls`` False: :data:`EVENT_BASE_OVERRIDES`, the settings without the floor-wall lines)."""
    overrides = EVENT_FRAME_OVERRIDES if walls else EVENT_BASE_OVERRIDES
    return replace(base if base is not None else NavigatorConfig(), **overrides)
