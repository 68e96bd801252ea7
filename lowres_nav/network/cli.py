"""``lowres-nav route``: train, select and evaluate per-route action classifiers."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..errors import UsageError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "route", help="per-route action classifiers for path networks (docs/networks.md)",
        description="Label a teach run from its odometry (the point lookahead_m further along "
                    "the path: left / forward / right by the heading change and threshold), "
                    "train a compact classifier on the 32x24 frames, pick which of several "
                    "route models fits a sequence, or score a model on a sequence.")
    sub = p.add_subparsers(dest="route_command", metavar="ACTION")
    t = sub.add_parser("train", help="label TEACH_DIR and train a model")
    t.add_argument("teach_dir", metavar="TEACH_DIR",
                   help="run folder with sequence/ (sim --record) or a teach route folder")
    t.add_argument("--out", required=True, metavar="MODEL", help="model file to write")
    t.add_argument("--allow-incomplete", action="store_true",
                   help="train even when TEACH_DIR's summary.json says its route was not "
                        "completed (the model then repeats what that run did)")
    t.add_argument("--lookahead", type=float, default=0.5, metavar="M",
                   help="label lookahead along the path, m (default 0.5)")
    t.add_argument("--threshold", type=float, default=15.0, metavar="DEG",
                   help="heading change that makes left/right, deg (default 15)")
    t.add_argument("--rule", choices=("heading", "bearing"), default="heading",
                   help="compare the heading there (default) or the bearing to the point")
    t.add_argument("--labels", choices=("odometry", "truth"), default="odometry",
                   help="label from the odometry (default) or the simulator's true poses")
    t.add_argument("--looks-as-turns", action="store_true",
                   help="label the teach run's looks (in-place turns out and back) by the "
                        "plain rule, as turns back; default: as where each look began "
                        "(the route went on there)")
    t.add_argument("--prototypes", type=int, default=120, metavar="K",
                   help="place prototypes along the route (default 120: 5,936 bytes)")
    t.add_argument("--turn-weight", type=float, default=2.0, metavar="W",
                   help="turn label runs get W times their share of the prototypes "
                        "(default 2)")
    t.add_argument("--turn-lead", type=float, default=0.0, metavar="M",
                   help="with odometry, a forward match answers a turn up to M m ahead on "
                        "the same leg (default 0; stored in the model)")
    s = sub.add_parser("select", help="which of several models fits a sequence")
    s.add_argument("models", nargs="+", metavar="MODEL")
    s.add_argument("--sequence", required=True, metavar="DIR")
    s.add_argument("--sure", type=float, default=None, metavar="MARGIN",
                   help="evidence margin over the runner-up that makes the choice sure "
                        "(default SELECT_SURE of the classifier)")
    s.add_argument("--deadband", type=float, default=None, metavar="D",
                   help="a frame counts against a route only where its cost is more than D "
                        "above the best route's (default SELECT_DEADBAND of the classifier)")
    s.add_argument("--forget", type=float, default=None, metavar="F",
                   help="fade the evidence by F a frame (0 < F <= 1; default 1: every frame "
                        "since the start counts)")
    e = sub.add_parser("eval", help="action accuracy of a model on a labelled sequence")
    e.add_argument("model", metavar="MODEL")
    e.add_argument("--sequence", required=True, metavar="DIR")
    e.add_argument("--labels", choices=("truth", "odometry"), default="truth",
                   help="labels to score against (default: the true poses, in the simulator)")
    p.set_defaults(func=_cmd_route)


def _cmd_route(args) -> int:
    from .classifier import label_actions, load_model, train
    from .data import load_sequence, teach_incomplete

    if args.route_command is None:
        raise UsageError("route needs an action: train, select or eval (the network map is "
                         "lowres-nav map RUN_DIR..., planning lowres-nav map plan)")
    if args.route_command == "train":
        if not 2 <= args.prototypes <= 1000:
            raise UsageError("--prototypes must be 2..1000")
        if not (args.turn_weight > 0 and 0 <= args.turn_lead <= 5):
            raise UsageError("--turn-weight must be > 0 and --turn-lead 0..5 m")
        why = teach_incomplete(args.teach_dir)
        if why and not args.allow_incomplete:
            raise UsageError(f"{why}: train on a run that did its route, or pass "
                             "--allow-incomplete")
        if why:
            print(f"warning: {why}; training anyway (--allow-incomplete)", file=sys.stderr)
        seq = load_sequence(args.teach_dir)
        poses = seq.odom if args.labels == "odometry" else seq.truth
        if poses is None:
            raise UsageError(f"{args.teach_dir}: no true poses (trajectory.csv) for --labels "
                             "truth")
        looks = not args.looks_as_turns
        labels = label_actions(poses[:, 0], poses[:, 1], poses[:, 2], args.lookahead,
                               args.threshold, args.rule, looks)
        model = train(seq.frames, labels, poses, prototypes=args.prototypes,
                      lookahead_m=args.lookahead, threshold_deg=args.threshold,
                      rule=args.rule, looks=looks, turn_weight=args.turn_weight,
                      turn_lead_m=args.turn_lead)
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        size = model.save(out)
        counts = {c: labels.count(c) for c in ("left", "forward", "right")}
        fit = _accuracy(model.predict_many(seq.frames, odom=poses), labels)
        print(f"route model -> {out}: {size} bytes ({size / 1024:.2f} KB); {len(seq.frames)} "
              f"frames, labels {counts} ({args.rule} rule, {args.lookahead:g} m, "
              f"{args.threshold:g} deg{'' if looks else ', looks as turns'}); route end {model.end_m:.2f} m; training accuracy "
              f"{fit:.3f}")
        return 0
    if args.route_command == "select":
        from .classifier import (SELECT_DEADBAND, SELECT_MISMATCH, SELECT_SURE,
                                 route_progress, selection_trace)

        if args.forget is not None and not 0.0 < args.forget <= 1.0:
            raise UsageError("--forget must be in (0, 1]")
        seq = load_sequence(args.sequence)
        # each frame against the model's prototypes near its odometry path and heading
        # from the sequence's start (the route's place), a fixed cost where the route has
        # none (it went elsewhere there); the evidence summed from the start, of the
        # differences above the dead band
        models = [load_model(m) for m in args.models]
        costs = np.stack([m.route_costs(seq.frames, seq.odom) for m in models])
        forget = 1.0 if args.forget is None else args.forget
        sure = SELECT_SURE if args.sure is None else args.sure
        band = SELECT_DEADBAND if args.deadband is None else args.deadband
        if band < 0:
            raise UsageError("--deadband must be >= 0")
        tr = selection_trace(costs, forget, sure, band)
        ev = tr.evidence[:, -1]
        best = int(tr.chosen[-1])
        for i in np.argsort(ev):
            fit = (costs[i] < SELECT_MISMATCH).mean()
            print(f"{costs[i].mean():8.4f}  {args.models[i]}  ({fit:.0%} of the frames fit "
                  f"it better than a mismatch; evidence {ev[i] - ev[best]:+.1f} over the "
                  "best)")
        path = route_progress(seq.odom, 0.0)
        print(f"selected: {args.models[best]} (margin {float(tr.margin[-1]):.1f} over the "
              f"runner-up; sure at >= {sure:g}" + ("" if forget == 1.0 else
                                                   f"; evidence fading by {forget:g} a frame")
              + ")")
        if tr.sure_from is not None:
            print(f"sure from frame {tr.sure_from} of {len(seq.frames)} ({path[tr.sure_from]:.2f} m along "
                  f"the odometry), the same choice ever since")
        else:
            print(f"not sure: the last frames' margin is below {sure:g} (the sequence "
                  "may be on a part two routes share, or on none of them)")
        return 0
    seq = load_sequence(args.sequence)
    model = load_model(args.model)
    poses = seq.truth if args.labels == "truth" else seq.odom
    if poses is None:
        raise UsageError(f"{args.sequence}: no true poses (trajectory.csv); use --labels "
                         "odometry")
    # labelled by the rule the model was trained with (stored in its header)
    labels = label_actions(poses[:, 0], poses[:, 1], poses[:, 2], model.lookahead_m,
                           model.threshold_deg, model.rule, model.looks)
    from .classifier import action_scores

    print(f"labels: {model.rule} rule, lookahead {model.lookahead_m:g} m, threshold "
          f"{model.threshold_deg:g} deg, looks {'as where they began' if model.looks else 'as turns'}, "
          f"from the {args.labels} poses")
    runs = (("image at the odometry's place (what the follower uses)",
             dict(odom=seq.odom)),
            ("image search along the route, no odometry", dict(prior=True)),
            ("current image alone", dict(prior=False)))
    for what, how in runs:
        sc = action_scores(model.predict_many(seq.frames, **how), labels)
        print(f"{what}: accuracy {sc['accuracy']:.3f}, balanced {sc['balanced']:.3f}, turn "
              f"recall {sc['turn_recall']:.3f} ({sc['turn_frames']} turn frames), always "
              f"forward {sc['always_forward']:.3f}, over {sc['frames']} labelled frames "
              f"(recall: " + ", ".join(f"{c} {sc['recall'][c]:.3f}" for c in sc["recall"]) + ")")
    return 0


def _accuracy(pred: list[str], labels: list[str]) -> float:
    pairs = [(p, lab) for p, lab in zip(pred, labels) if lab]
    return sum(p == lab for p, lab in pairs) / len(pairs) if pairs else float("nan")
