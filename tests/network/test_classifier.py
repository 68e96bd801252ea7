"""Labelling rule on constructed trajectories; the route model's file round trip and errors."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from lowres_nav.errors import InputError
from lowres_nav.network.classifier import (VERSION, RouteModel, label_actions, load_model,
                                           look_spans, train)


def left_turn_path(step=0.01, before=2.0, after=2.0, turn_frames=30, sign=1.0):
    """Straight ``before`` m east, an in-place 90 deg turn over ``turn_frames`` frames,
    then ``after`` m north (``sign`` -1: south, a right turn)."""
    xs, ys, ths = [], [], []
    n = int(round(before / step))
    for k in range(n + 1):
        xs.append(k * step), ys.append(0.0), ths.append(0.0)
    for k in range(1, turn_frames + 1):
        xs.append(before), ys.append(0.0), ths.append(sign * math.pi / 2 * k / turn_frames)
    for k in range(1, int(round(after / step)) + 1):
        xs.append(before), ys.append(sign * k * step), ths.append(sign * math.pi / 2)
    return np.array(xs), np.array(ys), np.array(ths)


@pytest.mark.parametrize("rule", ["heading", "bearing"])
def test_a_left_turn_is_labelled_left_from_half_a_metre_before(rule):
    x, y, th = left_turn_path()
    labels = label_actions(x, y, th, 0.5, 15.0, rule)
    first_left = labels.index("left")
    corner = 200  # the frame at the corner (2.0 m at 1 cm a frame)
    if rule == "heading":
        assert abs(first_left - (corner - 50)) <= 1  # 0.5 m before, within one frame
    else:  # the bearing to the point 0.5 m ahead passes 15 deg later: a < 0.5/(1+tan 15)
        a = 0.5 / (1 + math.tan(math.radians(15)))
        assert abs(first_left - (corner - a / 0.01)) <= 1
    assert set(labels[:first_left]) == {"forward"}
    # left up to the corner (during the in-place turn the heading still to come shrinks
    # below the threshold), then forward again once past it
    assert set(labels[first_left:corner + 1]) == {"left"}
    assert set(labels[corner + 31:corner + 31 + 100]) == {"forward"}
    assert labels[-1] == ""  # no path left to look ahead


def test_right_turn_threshold_and_lookahead_are_configurable():
    x, y, th = left_turn_path(sign=-1.0)
    labels = label_actions(x, y, th, 0.5, 15.0)
    assert "right" in labels and "left" not in labels
    assert labels.index("right") == pytest.approx(150, abs=1)
    assert label_actions(x, y, th, 1.0, 15.0).index("right") == pytest.approx(100, abs=1)
    # a gentle 10 deg bend is forward at 15 deg, right at 5 deg
    bend = np.linspace(0, -math.radians(10), len(x))
    assert "right" not in label_actions(x, y * 0, bend, 0.5, 15.0)
    with pytest.raises(InputError):
        label_actions(x, y, th, 0.0, 15.0)


def look_path(step=0.01, before=2.0, after=2.0, turn_frames=30, side=-1.0, then=0.0):
    """Straight ``before`` m east, an in-place look: 90 deg to ``side`` (-1 right) over
    ``turn_frames`` frames, 6 frames standing, back over ``turn_frames`` frames and on by
    ``then`` rad (0: back to east, a look; else a turn after the look), then ``after`` m
    on in the heading it ended with."""
    xs, ys, ths = [], [], []
    for k in range(int(round(before / step)) + 1):
        xs.append(k * step), ys.append(0.0), ths.append(0.0)
    out = side * math.pi / 2
    turn = list(np.linspace(0, out, turn_frames + 1)[1:]) + [out] * 6 + \
        list(np.linspace(out, then, turn_frames + 1)[1:])
    for t in turn:
        xs.append(before), ys.append(0.0), ths.append(t)
    for k in range(1, int(round(after / step)) + 1):
        xs.append(before + k * step * math.cos(then))
        ys.append(k * step * math.sin(then)), ths.append(then)
    return np.array(xs), np.array(ys), np.array(ths)


def test_a_look_out_and_back_is_not_labelled_as_a_turn():
    """The follower's look into a side before a ``forward`` (an in-place turn out and
    back) is not a turn of the route: labelled ``forward`` (where the look began), not
    with the turn back (``left`` after a look right: the teach runs of round 6 made the
    route models say "left" at junctions the route went straight through)."""
    x, y, th = look_path()
    assert look_spans(x, y, th) == [(200, 266)]  # from the pose it stopped in to the last
    assert set(label_actions(x, y, th)[:-50]) == {"forward"}
    plain = label_actions(x, y, th, looks=False)  # the reference's rule as it stands
    assert plain.count("left") > 30 and "right" not in plain
    # a look that ends in a turn (nothing on the side looked at: into the other) is a turn
    x, y, th = look_path(side=1.0, then=-math.pi / 2)
    assert look_spans(x, y, th) == []
    labels = label_actions(x, y, th)
    assert labels == label_actions(x, y, th, looks=False)
    assert labels.index("right") == pytest.approx(150, abs=1) and "left" not in labels[:200]
    # a real turn is a turn whatever the option
    x, y, th = left_turn_path()
    assert look_spans(x, y, th) == [] and label_actions(x, y, th) == \
        label_actions(x, y, th, looks=False)


def test_a_model_taught_with_a_look_says_forward_there(rng):
    """A teach run that looked right at a junction and drove on: the model's answer at
    the junction is ``forward`` (with the plain labels its look's frames said "left",
    and ``junction_action`` found that "left" at the junction's centre)."""
    x, y, th = look_path(before=4.0, after=3.0)
    n = len(x)
    frames = rng.integers(40, 60, (n, 24, 32)).astype(np.uint8)
    odom = np.stack([x, y, th], axis=1)
    new = train(frames, label_actions(x, y, th), odom, prototypes=40)
    old = train(frames, label_actions(x, y, th, looks=False), odom, prototypes=40,
                looks=False)
    answers = {}
    for name, model in (("new", new), ("old", old)):
        model.reset()
        for k in range(int(3.7 / 0.01)):  # driven to 0.3 m before the look's place
            model.predict(frames[k], odom[k])
        answers[name] = model.junction_action()
    assert answers == {"new": "forward", "old": "left"}
    assert new.looks and not old.looks


def test_the_look_flag_is_stored_and_older_models_keep_their_rule(tmp_path, rng):
    import struct
    import zlib

    frames, labels, odom = _toy_route(rng)
    for looks in (True, False):
        train(frames, labels, odom, prototypes=24, looks=looks).save(tmp_path / "m.model")
        assert load_model(tmp_path / "m.model").looks is looks
    data = train(frames, labels, odom, prototypes=24).to_bytes()
    assert len(train(*_toy_route(rng, per=100), prototypes=120).to_bytes()) == 5936
    v4 = bytearray(data[:-4])
    struct.pack_into("<H", v4, 8, 4)  # a version-4 file: its pad byte is not a flag
    (tmp_path / "v4.model").write_bytes(bytes(v4) + struct.pack("<I", zlib.crc32(bytes(v4))))
    assert load_model(tmp_path / "v4.model").looks is False
    odd = bytearray(data[:-4])
    struct.pack_into("<B", odd, 27, 6)  # flags this lowres-nav does not know
    (tmp_path / "odd.model").write_bytes(bytes(odd) + struct.pack("<I", zlib.crc32(bytes(odd))))
    with pytest.raises(InputError, match="corrupt"):
        load_model(tmp_path / "odd.model")


def _toy_route(rng, n_place=12, per=40):
    """A constructed route: ``n_place`` places one after another, each a bright bar at its
    own column and height, ``per`` noisy frames each, driven east at 1 cm a frame; the
    labels say ``left`` at place 4, ``right`` at place 8, ``forward`` elsewhere."""
    frames, labels = [], []
    for p in range(n_place):
        for _ in range(per):
            f = rng.integers(40, 60, (24, 32)).astype(np.uint8)
            col, row = (p * 5) % 28, (p * 7) % 16
            f[row:row + 8, col:col + 4] = 200
            frames.append(f)
            labels.append("left" if p == 4 else ("right" if p == 8 else "forward"))
    n = len(frames)
    odom = np.stack([np.arange(n) * 0.01, np.zeros(n), np.zeros(n)], axis=1)
    return np.stack(frames), labels, odom


def test_place_model_predicts_the_action_of_its_place_and_round_trips(tmp_path, rng):
    frames, labels, odom = _toy_route(rng)
    model = train(frames, labels, odom, prototypes=24)
    assert len(model.prototypes) == 24
    # every label run is one segment or more, in route order, none across a label change
    assert list(model.actions[:2]) == [1, 1] and set(model.actions) == {0, 1, 2}
    assert np.all(np.diff(model.progress) > 0)  # in route order
    fresh, _, _ = _toy_route(np.random.default_rng(7))  # a second traversal: new noise
    assert model.predict_many(fresh, prior=False) == labels
    assert model.predict_many(fresh, odom=odom) == labels
    # the search without odometry moves on at a limited rate: a few frames late at a change
    searched = model.predict_many(fresh, prior=True)
    assert np.mean([a == b for a, b in zip(searched, labels)]) > 0.9
    path = tmp_path / "r.model"
    size = model.save(path)
    assert size == path.stat().st_size == 52 + 24 * (45 + 1 + 2 + 1) + 4
    back = load_model(path)
    assert back.to_bytes() == model.to_bytes()
    assert np.array_equal(back.prototypes, model.prototypes)  # train returns the stored form
    assert back.predict_many(fresh, prior=False) == labels
    back.reset()
    for f, p in zip(fresh[:4 * 40 + 3], odom):
        back.predict(f, p)
    a, conf = back.predict(fresh[4 * 40 + 3], odom[4 * 40 + 3])
    assert a == "left" and 0.5 < conf <= 1.0
    assert back.place_distance(fresh) == pytest.approx(model.place_distance(fresh), rel=0.05)
    # the default cap keeps a route model within the reference's 6.2 KB
    big = train(*_toy_route(rng, n_place=40, per=20))
    assert len(big.to_bytes()) <= 6200


def _look_alike_route(rng, fresh_seed: int):
    """A 16-place toy route whose places 1 and 12 look the same but lead to different
    actions (12: "left", the rest "forward"): its teach frames, labels and odometry, its
    model, and a second traversal drawn with ``fresh_seed`` (the same look-alike)."""
    frames, labels, odom = _toy_route(rng, n_place=16)
    frames[12 * 40:13 * 40] = frames[1 * 40:2 * 40]
    labels = ["left" if 12 * 40 <= i < 13 * 40 else ("forward" if lab else lab)
              for i, lab in enumerate(labels)]
    model = train(frames, labels, odom, prototypes=32)
    fresh, _, _ = _toy_route(np.random.default_rng(fresh_seed), n_place=16)
    fresh[12 * 40:13 * 40] = fresh[1 * 40:2 * 40]
    return frames, labels, odom, model, fresh


def test_the_temporal_prior_keeps_route_order(rng):
    """Two places that look the same (1 and 12) but lead to different actions: from the
    image alone they are confused; the search along the route tells them apart."""
    _, _, _, model, fresh = _look_alike_route(rng, fresh_seed=3)
    alone = model.predict_many(fresh, prior=False)
    with_prior = model.predict_many(fresh, prior=True)
    place12, place1 = slice(12 * 40, 13 * 40), slice(1 * 40, 2 * 40)
    late = slice(12 * 40 + 10, 13 * 40)  # the search moves on at a limited rate
    assert with_prior[late] == ["left"] * 30 and with_prior[place1] == ["forward"] * 40
    assert alone[place12] != ["left"] * 40 or alone[place1] != ["forward"] * 40
    # what the teach run did at the place: the turn from just before it
    model.reset()
    for f in fresh[:12 * 40 - 10]:
        model.predict(f)
    assert model.junction_action() == "left"
    model.reset()
    for f in fresh[:1 * 40 + 20]:
        model.predict(f)
    assert model.junction_action() == "forward"


def test_the_odometry_window_tells_look_alike_places_apart(rng):
    """Places 1 and 12 look the same; with the odometry's progress the model matches each
    frame only against the prototypes near its place along the route, so the look-alike
    ahead is never taken, also one frame at a time (as the follower asks)."""
    frames, labels, odom, model, fresh = _look_alike_route(rng, fresh_seed=4)
    # the second traversal's odometry reads 3 % long: still within the window
    odo2 = odom * np.array([1.03, 1.0, 1.0])
    pred = model.predict_many(fresh, odom=odo2)
    assert pred[12 * 40 + 20:13 * 40] == ["left"] * 20 and "left" not in pred[:12 * 40 - 30]
    model.reset()
    one = [model.predict(f, tuple(p))[0] for f, p in zip(fresh, odo2)]
    assert one == pred
    # per-frame distances near the odometry's place: the right route fits better than a
    # route whose frames at the same progress are other places
    other = train(frames[::-1].copy(), labels[::-1], odom, prototypes=32)
    assert model.frame_distances(fresh, odo2).mean() < other.frame_distances(fresh, odo2).mean()


def test_the_search_finds_the_route_again_after_a_start_elsewhere(rng):
    frames, labels, odom = _toy_route(rng, n_place=16)
    model = train(frames, labels, odom, prototypes=32)
    fresh, _, _ = _toy_route(np.random.default_rng(5), n_place=16)
    late = fresh[10 * 40:]  # starts at place 10, not at the route's start
    states = model.states(late)
    assert model.actions[states[-1]] == 1 and states[-1] >= 28  # found: the last places


def test_action_scores_report_the_always_forward_baseline():
    from lowres_nav.network.classifier import action_scores

    labels = ["forward"] * 8 + ["left", "left", ""]
    sc = action_scores(["forward"] * 11, labels)
    assert sc["accuracy"] == pytest.approx(0.8) and sc["always_forward"] == pytest.approx(0.8)
    assert sc["turn_recall"] == 0.0 and sc["balanced"] == pytest.approx(0.5)
    sc = action_scores(["forward"] * 8 + ["left", "right", "left"], labels)
    assert sc["turn_recall"] == 0.5 and sc["frames"] == 10 and sc["turn_frames"] == 2


def test_corrupt_and_wrong_size_models(tmp_path, rng):
    frames, labels, odom = _toy_route(rng)
    data = bytearray(train(frames, labels, odom, prototypes=24).to_bytes())
    bad = tmp_path / "bad.model"
    flipped = bytearray(data)
    flipped[40] ^= 0xFF
    bad.write_bytes(bytes(flipped))
    with pytest.raises(InputError, match="corrupt"):
        load_model(bad)
    bad.write_bytes(b"not a model at all")
    with pytest.raises(InputError, match="not a lowres-nav route model"):
        load_model(bad)
    # a model made for 64x48 frames (header says so, checksum valid)
    import struct
    import zlib

    other = bytearray(data[:-4])
    struct.pack_into("<HH", other, 10, 64, 48)
    bad.write_bytes(bytes(other) + struct.pack("<I", zlib.crc32(bytes(other))))
    with pytest.raises(InputError, match="64x48"):
        load_model(bad)
    # old (version 1 and 2) models: told to train again (version 2 did not store its
    # labelling rule nor its route's end)
    for ver in (1, 2):
        old = bytearray(data[:-4])
        struct.pack_into("<H", old, 8, ver)
        old_path = tmp_path / "old.model"
        old_path.write_bytes(bytes(old) + struct.pack("<I", zlib.crc32(bytes(old))))
        with pytest.raises(InputError, match=f"version {ver}.*train it again"):
            load_model(old_path)
    # version 3 (no turn lead nor turn bias in its header): still read, its rule the
    # image alone within the odometry's window, as it was trained to be used
    v4 = train(frames, labels, odom, prototypes=24, turn_lead_m=0.3, turn_bias=0.25)
    body = bytearray(v4.to_bytes()[:-4])
    v3 = body[:44] + body[52:]
    struct.pack_into("<H", v3, 8, 3)
    old_path = tmp_path / "v3.model"
    old_path.write_bytes(bytes(v3) + struct.pack("<I", zlib.crc32(bytes(v3))))
    back3 = load_model(old_path)
    assert (back3.turn_lead_m, back3.turn_bias) == (0.0, 0.0)
    assert np.array_equal(back3.prototypes, v4.prototypes) and back3.end_m == v4.end_m
    assert (v4.turn_lead_m, v4.turn_bias) == (pytest.approx(0.3), 0.25)  # stored, v4
    assert load_model(old_path).to_bytes()[8] == VERSION  # written again as the current
    odd4 = bytearray(body)
    struct.pack_into("<f", odd4, 48, 1.5)  # a turn bias of 1.5: no distance left
    bad.write_bytes(bytes(odd4) + struct.pack("<I", zlib.crc32(bytes(odd4))))
    with pytest.raises(InputError, match="corrupt.*turn bias"):
        load_model(bad)
    # a labelling rule this lowres-nav does not know (checksum valid)
    odd = bytearray(data[:-4])
    struct.pack_into("<B", odd, 26, 7)
    bad.write_bytes(bytes(odd) + struct.pack("<I", zlib.crc32(bytes(odd))))
    with pytest.raises(InputError, match="corrupt.*rule"):
        load_model(bad)
    # truncated (checksum recomputed): the size does not match the header
    short = bytearray(data[:-4 - 51])
    bad.write_bytes(bytes(short) + struct.pack("<I", zlib.crc32(bytes(short))))
    with pytest.raises(InputError, match="corrupt"):
        load_model(bad)
    bad.write_bytes(bytes(other) + struct.pack("<I", zlib.crc32(bytes(other))))
    with pytest.raises(InputError, match="32x24"):
        RouteModel.from_bytes(bytes(data)).predict(np.zeros((48, 64), np.uint8))
    # the CLI: one line, exit 2
    r = subprocess.run([sys.executable, "-m", "lowres_nav", "route", "select", str(bad),
                        "--sequence", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.startswith("lowres-nav: error: ") and r.stderr.count("\n") == 1


def test_the_labelling_rule_and_the_route_end_are_stored(tmp_path, rng):
    frames, labels, odom = _toy_route(rng)
    model = train(frames, labels, odom, prototypes=24, lookahead_m=0.7, threshold_deg=20.0,
                  rule="bearing")
    model.save(tmp_path / "r.model")
    back = load_model(tmp_path / "r.model")
    assert (back.rule, back.lookahead_m, back.threshold_deg) == ("bearing", pytest.approx(0.7),
                                                                 pytest.approx(20.0))
    # the route ends where the teach odometry ended (479 frames at 1 cm: 4.79 m)
    assert back.end_m == pytest.approx(4.79, abs=1e-4)
    back.reset()
    ended = []
    for f, p in zip(frames, odom):
        back.predict(f, p)
        ended.append(back.at_end())
    first = ended.index(True)
    assert not any(ended[:first]) and all(ended[first:])
    assert odom[first, 0] == pytest.approx(4.79 - back.end_margin_m, abs=0.011)
    # without odometry nothing is known of the place along the route: never at the end
    back.reset()
    for f in frames:
        back.predict(f)
    assert not back.at_end()
    with pytest.raises(InputError, match="rule"):
        train(frames, labels, odom, rule="nearest")


def _sequence_folder(root, frames, poses):
    """A run folder as ``sim --record`` writes it: sequence/ frames and odometry, the
    true poses in trajectory.csv."""
    import cv2

    seq = root / "sequence"
    seq.mkdir(parents=True)
    for i, f in enumerate(frames):
        cv2.imwrite(str(seq / f"frame_{i:06d}.png"), f)
    rows = "\n".join(f"{x},{y},{t}" for x, y, t in poses)
    (seq / "odometry.csv").write_text("x,y,theta\n" + rows + "\n")
    (root / "trajectory.csv").write_text("x,y,theta\n" + rows + "\n")


def test_route_eval_labels_by_the_models_own_rule(tmp_path, rng):
    """``route eval`` scores against labels made with the model's stored rule: on a path
    that turns in place, the heading rule labels 50 frames left before the turn, the
    bearing rule fewer (a heading-labelled model scored by the bearing rule, as eval
    used to do, would count the difference as misses)."""
    x, y, th = left_turn_path(step=0.01, before=2.0, after=1.5)
    n = len(x)
    frames = rng.integers(40, 60, (n, 24, 32)).astype(np.uint8)
    poses = np.stack([x, y, th], axis=1)
    _sequence_folder(tmp_path / "seq", frames, poses)
    out = {}
    for rule in ("heading", "bearing"):
        model = tmp_path / f"{rule}.model"
        r = subprocess.run([sys.executable, "-m", "lowres_nav", "route", "train",
                            str(tmp_path / "seq"), "--out", str(model), "--rule", rule],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert f"{rule} rule" in r.stdout
        r = subprocess.run([sys.executable, "-m", "lowres_nav", "route", "eval", str(model),
                            "--sequence", str(tmp_path / "seq")], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert r.stdout.startswith(f"labels: {rule} rule, lookahead 0.5 m, threshold 15 deg, "
                                   "looks as where they began")
        out[rule] = r.stdout
    labels = {rule: label_actions(x, y, th, 0.5, 15.0, rule) for rule in out}
    for rule, text in out.items():
        turns = sum(lab != "forward" for lab in labels[rule] if lab)
        assert f"({turns} turn frames)" in text
    assert labels["heading"].count("left") != labels["bearing"].count("left")


def _diverging_costs(shared=100, after=60, noise=0.05, seed=0):
    """Constructed route costs (3 models x frames) of a traversal of route 0: routes 0 and
    1 share their first ``shared`` frames (same costs, 1.5 +- noise: the same corridor),
    route 2 is elsewhere from the start; after the shared part route 1 goes elsewhere
    (its cost 2.7, another route's images) and then has no prototype there (4)."""
    rng = np.random.default_rng(seed)
    n = shared + after
    c = np.empty((3, n))
    c[0] = 1.5 + noise * rng.standard_normal(n)
    c[1] = c[0]  # the same corridor: the same prototypes' distances
    c[1, shared:shared + 20] = 2.7
    c[1, shared + 20:] = 4.0
    c[2] = 2.6 + noise * rng.standard_normal(n)
    return c


def test_selection_is_not_sure_where_two_routes_share_their_start():
    from lowres_nav.network.classifier import SELECT_SURE, selection_trace

    costs = _diverging_costs()
    tr = selection_trace(costs, deadband=0.0)  # every difference counts
    # on the shared part: routes 0 and 1 tie, the margin is 0 (not sure), route 2 out
    assert set(tr.chosen[:100].tolist()) <= {0, 1}
    assert not tr.sure[:100].any() and np.all(tr.margin[:100] < 1e-9)
    # once they diverge: route 0, sure once the runner-up is SELECT_SURE behind
    # (1.2 a frame for 20 frames, then 2.5 a frame: 20 / 1.2 = 17 frames after apart)
    assert tr.chosen[100:].tolist() == [0] * 60
    assert abs(tr.sure_from - (99 + SELECT_SURE / 1.2)) <= 2
    assert tr.sure[tr.sure_from:].all() and not tr.sure[:tr.sure_from].any()
    # a route that is elsewhere from the start: sure early (1.1 a frame)
    tr2 = selection_trace(costs[[0, 2]], deadband=0.0)
    assert tr2.chosen.tolist() == [0] * 160 and abs(tr2.sure_from - SELECT_SURE / 1.1) <= 2


def test_selection_never_sure_when_the_routes_do_not_diverge():
    from lowres_nav.network.classifier import selection_trace

    costs = _diverging_costs(shared=160, after=0)
    tr = selection_trace(costs)
    assert tr.sure_from is None and not tr.sure.any()


def test_the_dead_band_keeps_a_same_corridor_bias_from_making_it_sure():
    """Two routes' models on the same corridor: one fits a little better all along (0.25
    less, +- 0.25), an image difference, not a place difference. Summed, that bias makes
    a choice "sure" after some 80 frames; with the dead band only clear differences
    count, and once the routes part (the other 1.5 worse) it is sure within 20 frames."""
    from lowres_nav.network.classifier import SELECT_DEADBAND, SELECT_SURE, selection_trace

    rng = np.random.default_rng(1)
    n = 1500
    c = np.empty((2, n))
    c[0] = 1.6 + 0.1 * rng.standard_normal(n)
    c[1] = c[0] + 0.25 + 0.25 * rng.standard_normal(n)
    c[1, 1000:] = c[0, 1000:] + 1.5 + 0.1 * rng.standard_normal(500)
    plain = selection_trace(c, deadband=0.0)
    assert plain.sure[:1000].any() and int(np.argmax(plain.sure)) < 200
    band = selection_trace(c)
    assert SELECT_DEADBAND > 0.5 and not band.sure[:1000].any()
    per_frame = 1.5 - SELECT_DEADBAND
    assert band.sure_from is not None and band.chosen[-1] == 0
    assert 1000 <= band.sure_from <= 1000 + SELECT_SURE / per_frame + 5


def test_fading_evidence_forgets_an_early_mistake():
    """Early frames that favour the wrong route (e.g. a start offset the other route's
    teach run happened to share): from the start the wrong choice lasts until the sum
    catches up; with a forgetting factor the evidence of the last ~1/(1-F) frames wins
    sooner. The evidence itself is the recursion a[t] = F a[t-1] + c[t]."""
    from lowres_nav.network.classifier import route_evidence, select_route

    c = np.array([[3.0] * 50 + [1.5] * 100,
                  [1.5] * 50 + [2.0] * 100])
    a = route_evidence(c, 0.9, deadband=0.0)  # above the best model's cost each frame
    assert a[0, 0] == pytest.approx(1.5) and a[0, 1] == pytest.approx(0.9 * 1.5 + 1.5)
    assert a[1, 0] == 0.0 and a[1, 50] == pytest.approx(0.5)
    rel = c - c.min(axis=0)
    assert np.allclose(route_evidence(c, 1.0, 0.0), np.cumsum(rel, axis=1))
    assert np.allclose(route_evidence(c, 1.0, 0.25), np.cumsum(np.maximum(rel - 0.25, 0),
                                                               axis=1))
    # from the start: 50 frames 1.5 behind take 150 frames 0.5 ahead to make up
    assert (select_route(c, deadband=0.0) == 1).all()
    # fading by 0.95 a frame: the early lead (about 27.7) is gone some 26 frames on
    fade = select_route(c, 0.95, deadband=0.0)
    first = int(np.argmax(fade == 0))
    assert 72 <= first <= 80 and (fade[first:] == 0).all() and (fade[:first] == 1).all()
    with pytest.raises(InputError, match="forgetting"):
        route_evidence(c, 0.0)


def test_route_select_reports_its_margin_and_where_it_became_sure(tmp_path, rng):
    """Two toy routes that share their first places, then go to other places: ``route
    select`` on a traversal of the first says it, its margin, and the frame it became
    sure at, after the frames where the two are the same."""
    frames, labels, odom = _toy_route(rng, n_place=12)
    other = frames.copy()
    other[6 * 40:] = frames[6 * 40:][::-1]  # places 0-5 the same, then others
    train(frames, labels, odom, prototypes=24).save(tmp_path / "a.model")
    train(other, labels, odom, prototypes=24).save(tmp_path / "b.model")
    fresh, _, _ = _toy_route(np.random.default_rng(9), n_place=12)
    _sequence_folder(tmp_path / "seq", fresh, odom)
    r = subprocess.run([sys.executable, "-m", "lowres_nav", "route", "select",
                        str(tmp_path / "b.model"), str(tmp_path / "a.model"),
                        "--sequence", str(tmp_path / "seq")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert f"selected: {tmp_path / 'a.model'} (margin " in r.stdout
    line = [s for s in r.stdout.splitlines() if s.startswith("sure from frame")][0]
    at = int(line.split()[3])
    assert 6 * 40 - 20 <= at < 8 * 40  # where the two routes part, not before
    r = subprocess.run([sys.executable, "-m", "lowres_nav", "route", "select",
                        str(tmp_path / "a.model"), "--sequence", str(tmp_path / "seq"),
                        "--forget", "1.5"], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1


def test_the_turn_lead_answers_a_turn_just_ahead_on_the_same_leg(tmp_path, rng):
    """With ``turn_lead_m`` a forward match answers the turn of a prototype up to that far
    ahead (the toy route's left is at 1.6-2.0 m): earlier by at most the lead and one
    prototype, the same after it; the image-alone answer is untouched; stored."""
    frames, labels, odom = _toy_route(rng)
    fresh, _, _ = _toy_route(np.random.default_rng(7))
    plain = train(frames, labels, odom, prototypes=24)
    lead = train(frames, labels, odom, prototypes=24, turn_lead_m=0.3)
    p0 = plain.predict_many(fresh, odom=odom)
    p1 = lead.predict_many(fresh, odom=odom)
    first0, first1 = p0.index("left"), p1.index("left")
    assert first0 == 160 and 160 - 30 - 25 <= first1 < 160
    assert p1[160:260] == p0[160:260] and p1[:first1] == p0[:first1]  # right at 3.2 m
    assert lead.predict_many(fresh, prior=False) == plain.predict_many(fresh, prior=False)
    lead.reset()
    one = [lead.predict(f, tuple(o))[0] for f, o in zip(fresh, odom)]
    assert one == p1
    lead.save(tmp_path / "lead.model")
    assert load_model(tmp_path / "lead.model").predict_many(fresh, odom=odom) == p1


def test_route_train_refuses_a_teach_run_that_did_not_complete_its_route(tmp_path, rng):
    """A model repeats what its teach run did: ``route train`` on a run whose summary says
    the route was not completed exits 2 with one line; ``--allow-incomplete`` trains
    anyway with a warning; a completed run, and a folder without summary, train."""
    import json

    x, y, th = left_turn_path(step=0.02, before=1.0, after=1.0)
    frames = rng.integers(40, 60, (len(x), 24, 32)).astype(np.uint8)
    _sequence_folder(tmp_path / "seq", frames, np.stack([x, y, th], axis=1))
    route = {"instructions": ["right", "forward", "left", "forward"],
             "taken": ["right", "forward", "left"], "completed": False}
    summary = tmp_path / "seq" / "summary.json"
    summary.write_text(json.dumps({"route": route, "stop_reason": "route done"}))
    model = tmp_path / "m.model"

    def train_cli(*extra):
        return subprocess.run([sys.executable, "-m", "lowres_nav", "route", "train",
                               str(tmp_path / "seq"), "--out", str(model), *extra],
                              capture_output=True, text=True)

    r = train_cli()
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "did not complete its route (instructed R,F,L,F, took R,F,L" in lines[0]
    assert "--allow-incomplete" in lines[0]
    assert not model.exists() and r.stdout == ""
    # the sequence/ folder itself names the same run
    r = subprocess.run([sys.executable, "-m", "lowres_nav", "route", "train",
                        str(tmp_path / "seq" / "sequence"), "--out", str(model)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "did not complete" in r.stderr
    r = train_cli("--allow-incomplete")
    assert r.returncode == 0, r.stderr
    assert r.stderr.startswith("warning: ") and "training anyway" in r.stderr
    assert model.is_file() and "route model ->" in r.stdout
    model.unlink()
    summary.write_text(json.dumps({"route": {**route, "completed": True}}))
    r = train_cli()
    assert r.returncode == 0 and r.stderr == "", r.stderr
    summary.unlink()  # no summary (a live recording): nothing to check
    assert train_cli().returncode == 0
