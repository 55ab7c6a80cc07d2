"""The per-robot entities of the Rerun sink, built in bulk from `RobotArrays`.

field/robots/N/...  pose (+heading, cov), vision, robots_seen, ball/moving (+cov, velocity),
                    ball/stationary (+cov), team_ball (+var), goalie/... (goalie only)
plots/robots/N/...  w/value, w/threshold, distance/*, speed/*, variance/*
states/robots/N/... mode, stance, state, action   (StateChange lanes)
log/robots/N/decisions                             (TextLog, one row per decision change)
text/robots/N/decision                             (TextDocument, every decision tick)
(what-if entities, beside these: whatif.py)

Uncertainty (covariance ellipses, variance circles) is clipped to the field and drawn faint
past shapes.FAINT_RADIUS_MM or FAINT_UNSEEN_S; the chosen mode's point is the top mark.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from offnao.sinks import shapes as draw
from offnao.sinks.rerun.camera import send_camera
from offnao.sinks.rerun.columns import RobotArrays
from offnao.sinks.rerun.plots import series_style
from offnao.sinks.rerun.whatif import logged_doc, send_whatif

_u32 = draw.rgba32

# screen-space sizes (negative radii are UI points in Rerun)
PT_CHOSEN, PT_OTHER = -7.0, -3.5
LN_CHOSEN, LN_OTHER, LN_FAINT = -2.0, -1.0, -0.75
# draw order: faint uncertainty under everything, the chosen mode's point over everything
ORDER_FAINT, ORDER_CHOSEN = 3.0, 40.0    # (Rerun's default for points is 30, lines 20)


def _pick(mask: np.ndarray, yes, no) -> np.ndarray:
    return np.where(mask, yes, no)


def _shapes(path: str, send, fr, t, rows: np.ndarray, strips: np.ndarray, faint: np.ndarray, colours,
            radius, order) -> None:
    """Uncertainty outlines, one per row in `rows`: faint ones thin, FAINT_ALPHA and under the
    other marks; the others with `colours`, `radius` and `order` (one value, or one per outline)."""
    colours = np.broadcast_to(np.asarray(colours, dtype=np.uint32), faint.shape)
    send(path, fr, t, rr.LineStrips2D.columns(
        strips=strips, colors=_pick(faint, (colours & np.uint32(0xFFFFFF00)) | np.uint32(draw.FAINT_ALPHA),
                                    colours).astype(np.uint32),
        radii=_pick(faint, LN_FAINT, radius).astype(np.float32),
        draw_order=_pick(faint, ORDER_FAINT, order).astype(np.float32)).partition(rows.astype(np.int32)))


def send_robot(sink, a: RobotArrays) -> None:
    # Rerun stores positions as float32: a coordinate beyond its range (a hostile or broken
    # log's 1e308) becomes infinite, drawn nowhere, without numpy's overflow warning
    with np.errstate(over="ignore", invalid="ignore"):
        _send_robot(sink, a)


def _send_robot(sink, a: RobotArrays) -> None:
    send_camera(sink, a)
    rid = a.robot
    fr, t = a.frame, a.time_ns
    send, static = sink._send, sink._static
    base = f"field/robots/{rid}"
    colour = draw.robot_colour(rid)
    i32 = lambda m: m.astype(np.int32)  # noqa: E731

    if base not in sink._styled:
        sink._styled.add(base)
        label = f"{rid} {a.role}" if a.role else str(rid)
        static(f"{base}/pose", rr.Points2D.from_fields(colors=_u32(colour), radii=100.0, labels=label,
                                                       show_labels=True, draw_order=5))
        static(f"{base}/pose/heading", rr.Arrows2D.from_fields(colors=_u32(colour), radii=20.0, draw_order=5))
        static(f"{base}/vision", rr.Points2D.from_fields(colors=_u32(draw.VISION), radii=-3.0, draw_order=6))
        static(f"{base}/robots_seen", rr.Points2D.from_fields(colors=_u32(draw.SIGHTED), radii=-4.0, draw_order=6))
        static(f"{base}/team_ball", rr.Points2D.from_fields(colors=_u32(draw.TEAM), radii=-5.0, draw_order=7))

    # --- pose, heading, covariance
    hp = a.has_pose
    if hp.any():
        send(f"{base}/pose", fr, t, rr.Points2D.columns(positions=a.pose[hp, :2]).partition(i32(hp)))
        send(f"{base}/pose/heading", fr, t, rr.Arrows2D.columns(
            origins=a.pose[hp, :2], vectors=draw.heading_arrows(a.pose[hp])).partition(i32(hp)))
        strips, radius = draw.uncertainty(a.pose[hp, :2], a.pose_cov[hp], field=sink.field)
        _shapes(f"{base}/pose/cov", send, fr, t, hp, strips, draw.faint(radius), _u32(colour, 200), -1.0, 5.0)

    # --- raw vision (robot-relative polar -> field through the pose)
    send(f"{base}/vision", fr, t, rr.Points2D.columns(positions=a.vision_field[a.seen]).partition(i32(a.seen)))

    # --- the robots its camera saw (polar -> field through the pose; none at a tick: cleared).
    # From the first batch with a sighting on, every batch is sent, empty ticks too: a batch
    # without any would otherwise leave the previous one's last points on screen
    if a.sighted.any():
        sink._sighting_robots.add(rid)
    if rid in sink._sighting_robots:
        send(f"{base}/robots_seen", fr, t, rr.Points2D.columns(positions=a.sightings_field).partition(
            a.sighted.astype(np.int32)))

    # --- both ball modes, the chosen one highlighted
    ok = a.ball_valid
    for mode, pos, cov, hue, chosen in (
            ("moving", a.mov_field, a.mov_cov_field, draw.MOVING, a.moving_chosen),
            ("stationary", a.sta_field, a.sta_cov_field, draw.STATIONARY, ~a.moving_chosen)):
        c = chosen[ok]
        colours = _pick(c, _u32(hue), _u32(draw.dim(hue))).astype(np.uint32)
        send(f"{base}/ball/{mode}", fr, t, rr.Points2D.columns(
            positions=pos[ok], colors=colours, radii=_pick(c, PT_CHOSEN, PT_OTHER).astype(np.float32),
            draw_order=_pick(c, ORDER_CHOSEN, 8.0).astype(np.float32)).partition(i32(ok)))
        strips, radius = draw.uncertainty(pos[ok], cov[ok], field=sink.field)
        _shapes(f"{base}/ball/{mode}/cov", send, fr, t, ok, strips, draw.faint(radius, a.unseen_s[ok]), colours,
                _pick(c, LN_CHOSEN, LN_OTHER), _pick(c, 8.5, 8.0))
        if mode == "moving":
            send(f"{base}/ball/moving/velocity", fr, t, rr.Arrows2D.columns(
                origins=pos[ok], vectors=a.mov_v_field[ok] * draw.VELOCITY_HORIZON_S, colors=colours,
                radii=_pick(c, LN_CHOSEN, LN_OTHER).astype(np.float32),
                draw_order=_pick(c, 8.5, 8.0).astype(np.float32)).partition(i32(ok)))

    # --- team ball and its variance (N_SIGMA standard deviations)
    tv = a.team_valid & np.isfinite(a.team[:, 0])
    send(f"{base}/team_ball", fr, t, rr.Points2D.columns(positions=a.team[tv, :2]).partition(i32(tv)))
    strips, radius = draw.uncertainty(a.team[tv, :2], var=a.team[tv, 2], field=sink.field)
    _shapes(f"{base}/team_ball/var", send, fr, t, tv, strips, draw.faint(radius), _u32(draw.TEAM, 200), -1.0, 7.0)

    # --- the robot's own filter's ball (a bag's SeBallsAbsolute), beside offnao's
    tb = np.isfinite(a.their[:, 0])
    if tb.any():
        if f"{base}/their_ball" not in sink._styled:
            sink._styled.add(f"{base}/their_ball")
            static(f"{base}/their_ball", rr.Points2D.from_fields(colors=_u32(draw.THEIRS), radii=-5.0, labels="theirs",
                                                                 show_labels=False, draw_order=7))
        send(f"{base}/their_ball", fr, t, rr.Points2D.columns(positions=a.their[tb]).partition(i32(tb)))

    # --- the goalie: its line with squat/dive ranges, intercept point and line
    hd = a.has_decision
    if hd.any():
        g = f"{base}/goalie"
        if g not in sink._styled:
            sink._styled.add(g)
            static(f"{g}/squat_range", rr.LineStrips2D.from_fields(colors=_u32(draw.SQUAT, 220), radii=-2.0,
                                                                   draw_order=4))
            static(f"{g}/dive_range", rr.LineStrips2D.from_fields(colors=_u32(draw.DIVE, 160), radii=-1.25,
                                                                  draw_order=4))
            static(f"{g}/intercept", rr.Points2D.from_fields(colors=_u32(draw.INTERCEPT), radii=-5.0,
                                                             draw_order=10))
            static(f"{g}/intercept_line", rr.LineStrips2D.from_fields(colors=_u32(draw.INTERCEPT, 150),
                                                                      radii=-1.0, draw_order=10))
        gl = draw.goalie_line(a.pose[hd])
        send(f"{g}/squat_range", fr, t, rr.LineStrips2D.columns(strips=gl.squat).partition(i32(hd)))
        send(f"{g}/dive_range", fr, t, rr.LineStrips2D.columns(
            strips=gl.dive.reshape(-1, 2, 2)).partition(2 * i32(hd)))
        hit = hd & np.isfinite(a.intercept_field[:, 0]) & ok
        pt = a.intercept_field
        send(f"{g}/intercept", fr, t, rr.Points2D.columns(positions=pt[hit]).partition(i32(hit)))
        seg = draw.clip_to_field(np.stack([a.est_field[hit], pt[hit]], 1), sink.field)
        send(f"{g}/intercept_line", fr, t, rr.LineStrips2D.columns(strips=seg).partition(i32(hit)))

    # --- time series
    p = f"plots/robots/{rid}"
    series = [
        ("w", "value", a.w, ok),
        ("w", "threshold", np.full(len(fr), sink.threshold), None),
        ("distance", "estimate", a.distance, ok),
        ("distance", "truth", a.truth_distance, None),
        ("speed", "estimate", a.speed, ok),
        ("speed", "truth", a.truth_speed, None),
        ("variance", "ball", a.est_var, ok),
        ("variance", "team", a.team[:, 2], tv),
        ("variance", "pose", a.pose_cov[:, 0, 0] + a.pose_cov[:, 1, 1], hp),
    ]
    for view, name, values, mask in series:
        m = np.isfinite(values) if mask is None else (mask & np.isfinite(values))
        if not m.any():
            continue
        sink._style_series(f"{p}/{view}/{name}", *series_style(rid, view, name))
        send(f"{p}/{view}/{name}", fr, t, rr.Scalars.columns(scalars=values[m]), mask=m)
    if a.seen.any():
        sink._style_series(f"{p}/distance/vision", *series_style(rid, "distance", "vision"), points=True)
        send(f"{p}/distance/vision", fr, t, rr.Scalars.columns(scalars=a.vision[a.seen, 0]), mask=a.seen)

    # --- states over time (one row per change)
    s = f"states/robots/{rid}"
    lanes = [("mode", a.mode), ("stance", a.stance)]
    if hd.any():
        lanes += [("state", a.state), ("action", a.action)]
    for name, values in lanes:
        vals = [v if v is not None else None for v in values]
        if name in ("state", "action"):
            vals = [v for v, d in zip(vals, hd) if d]
            sub_fr, sub_t = fr[hd], t[hd]
        else:
            sub_fr, sub_t = fr, t
        ch = sink._changes((rid, name), vals)
        if not ch.any():
            continue
        changed = [v for v, c in zip(vals, ch) if c]
        sink._note_values(name, changed)
        send(f"{s}/{name}", sub_fr, sub_t, rr.StateChange.columns(state=changed), mask=ch)

    # --- decisions: text log on each change, the full current decision as a document
    if hd.any():
        keys = [(st, ac, rg) for st, ac, rg, d in zip(a.state, a.action, a.region, hd) if d]
        reasons = [rs for rs, d in zip(a.reason, hd) if d]
        why = [w for w, d in zip(a.why_not, hd) if d]
        ch = sink._changes((rid, "decision"), keys)
        if ch.any():
            text = [f"{k[0]} → {k[1]}: {rs}" + (f" · why not: {w}" if w else "")
                    for k, rs, w, c in zip(keys, reasons, why, ch) if c]
            send(f"log/robots/{rid}/decisions", fr[hd], t[hd],
                 rr.TextLog.columns(text=text, level=["INFO"] * len(text)), mask=ch)
        ip = a.intercept_field[hd]
        logged = logged_doc(a) if sink.whatif else [("", "")] * int(hd.sum())
        docs = [
            f"**robot {rid}** · frame {f} · t = {ti / 1e9:.3f} s\n\n"
            f"**state** `{k[0]}` · **action** `{k[1]}`"
            + (f" · **region** `{k[2]}`" if k[2] else "")
            + (f" · **crossing** ({p[0]:.0f}, {p[1]:.0f}) mm (field)" if np.isfinite(p[0]) else "")
            + lg[0] + f"\n\n{rs}"
            + (f"\n\n**why not:** {w}" if w else "")
            + lg[1]
            for f, ti, k, rs, p, w, lg in zip(fr[hd], t[hd], keys, reasons, ip, why, logged)]
        send(f"text/robots/{rid}/decision", fr[hd], t[hd],
             rr.TextDocument.columns(text=docs, media_type=["text/markdown"] * len(docs)))
    if sink.whatif:
        send_whatif(sink, a)


def send_state_styles(sink) -> None:
    """Colours for the state lanes (StateConfiguration)."""
    for rid in sorted(sink.cols):
        for name in ("mode", "stance", "state", "action", "state_logged", "action_logged", "decision_diff"):
            path = f"states/robots/{rid}/{name}"
            if path not in sink.summary.rows:
                continue
            kind = name.removesuffix("_logged")     # a logged lane shares its values' colours
            values = sink._values.get(kind, [])
            if name == "decision_diff":
                values = ["same", "differs"]
                colours = np.array([_u32(draw.SAME), _u32(draw.DIFFERS)], dtype=np.uint32)
            elif name == "mode":
                colours = np.array([_u32(draw.MOVING if v == "moving" else draw.STATIONARY) for v in values], dtype=np.uint32)
            else:
                colours = np.array([_u32(draw.PALETTE[i % len(draw.PALETTE)]) for i in range(len(values))], dtype=np.uint32)
            sink._static(path, rr.StateConfiguration(values=values, labels=values, colors=colours))
