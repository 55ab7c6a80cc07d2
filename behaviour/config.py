"""Every behaviour threshold in one frozen object: default, allowed range, source.

The report is ../shared/seed/000_0015c6dc47b54c22.txt (chapter 4). Numbers the report gives
are the defaults; numbers it leaves open say "(ours)" and why (docs/behaviour.md).
``behaviour_preset("seed")`` is the report as written; ``behaviour_preset("physical")`` (the
default elsewhere) changes only the fields in ``PHYSICAL_CHANGES``, each for a documented
reason. Override a field with ``dataclasses.replace(cfg, name=value)`` (offnao.pipeline.config
does this for ``behaviour.NAME=VALUE``); every value is validated when the config is built.

**The field.** The goal's geometry comes from the field preset (``field``, a
``replay.core.field`` name: the log's), never from 2011 constants. The report's positions
are stated on the 2011 field (goal line at x = -3000); they are kept as distances from our
goal line (``*_dx_mm``) and from the goal's centre line y = 0, and the absolute targets,
posts and box are derived properties (``goal_line_x_mm``, ``left_target_x_mm``, ...). On
``spl2011`` they are exactly the report's numbers.

Units: mm, mm/s, seconds, radians (angles the report gives in degrees are stored in degrees
where the name says ``_deg``), frames (camera frames, 30 per second).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property

from replay.core.field import FIELDS, FieldGeometry
from replay.core.params import param, validate

PRESETS = ("physical", "seed")


@dataclass(frozen=True)
class BehaviourConfig:
    # ------------------------------------------------------------ the field (§4.1.2, §4.1.4)
    field: str = param("spl2011", choices=tuple(FIELDS), cite="(ours) the field preset the goal is on: the "
                       "log's; spl2011 is the report's (goal line at x = -3000)")
    box_margin_mm: float = param(150.0, ge=0.0, le=2000.0, cite="(ours) 'left the box' (§4.1.6) = outside by this much")

    # ------------------------------------------------------------ find / track ball (§4.1.1)
    ball_lost_frames: int = param(60, ge=1, le=100000, cite="(ours) own ball lost after this many unseen frames (2 s)")
    find_bottom_scan_s: float = param(2.0, ge=0.0, le=60.0, cite="§4.1.1 head scans with the bottom camera first; "
                                      "the duration (ours)")
    find_top_scan_s: float = param(2.0, ge=0.0, le=60.0, cite="§4.1.1 ... then the top camera, then oscillate; "
                                   "the duration (ours)")
    find_osc_amplitude_deg: float = param(60.0, gt=0.0, le=180.0, cite="§4.1.1 'oscillated ... at an angle of 60 degrees'")
    find_osc_tolerance_rad: float = param(0.1, ge=0.0, le=1.0, cite="(ours) reverse this close to +-amplitude")
    far_half_x_mm: float = param(0.0, ge=-5000.0, le=5000.0, cite="(ours) the halfway line: §4.1.1/§4.1.2 speak of "
                                 "the far side and the own side of the field")
    camera_near_mm: float = param(800.0, ge=0.0, le=10000.0, cite="§4.3/§6.3 camera switching by distance; the "
                                  "number (ours): bottom camera below this ...")
    camera_far_mm: float = param(1200.0, ge=0.0, le=10000.0, cite="(ours) ... back to the top camera above this")

    # ------------------------------------------------------------ patrol (§4.1.2)
    region_side_deg: float = param(38.0, ge=0.0, le=90.0, cite="§4.1.2 left above 38 deg, right below -38 deg")
    region_centre_deg: float = param(33.0, ge=0.0, le=90.0, cite="§4.1.2 centre within +-33 deg (5 deg hysteresis)")
    side_target_dx_mm: float = param(330.0, ge=0.0, le=3000.0, cite="§4.1.2 side targets x = -2670 on the 2011 "
                                     "field: 330 mm in front of the goal line")
    side_target_abs_y_mm: float = param(520.0, ge=0.0, le=3000.0, cite="§4.1.2 side targets y = +-520")
    centre_target_dx_mm: float = param(400.0, ge=0.0, le=3000.0, cite="§4.1.2 'the ideal space forward from the "
                                       "goal was 40 centimetres' (x = -2600)")
    arrive_mm: float = param(100.0, gt=0.0, le=2000.0, cite="§4.1.2 within 10 cm the current region is updated")
    face_ball_deg: float = param(45.0, ge=0.0, le=180.0, cite="§4.1.2 turn to the ball only past 45 deg relative")
    face_ball_done_deg: float = param(10.0, ge=0.0, le=180.0, cite="(ours) ... and keep turning until within this")
    patrol_readjust_mm: float = param(0.0, ge=0.0, le=5000.0, cite="§6.3 the goalie 'would not readjust'; "
                                      "re-walk if this far off target (ours); 0 = never (the report)")

    # ------------------------------------------------------------ localise (§4.1.3)
    localised_pos_sd_mm: float = param(300.0, gt=0.0, le=10000.0, cite="§4.1.3 footnote 1 (variance in position "
                                       "and heading); the numbers (ours): sqrt(var_x + var_y) below this ...")
    localised_theta_sd_rad: float = param(0.3, gt=0.0, le=4.0, cite="(ours) ... and sqrt(var_theta) below this")
    seen_while_frames: int = param(30, ge=1, le=100000, cite="§4.1.3 'seen the ball for awhile'; (ours) 30 frames")
    not_seen_while_frames: int = param(90, ge=1, le=100000, cite="§4.1.3 'not seen the ball for awhile'; (ours) 90")
    stationary_sure_frames: int = param(15, ge=1, le=100000, cite="§4.1.3 'sure the ball is not moving'; (ours) 15")
    rescan_s: float = param(10.0, ge=0.0, le=600.0, cite="§4.1.3 rule 2: '10 seconds had passed since the last scan'")
    localise_scan_s: float = param(4.0, gt=0.0, le=60.0, cite="(ours) a scan ends when localised or after this long")
    localise_side_yaw_rad: float = param(1.0, ge=0.0, le=2.0857, cite="§4.1.3 look at the near post first; the "
                                         "head yaw (ours)")

    # ------------------------------------------------------------ defend (§4.1.4)
    defend_distance_mm: float = param(2000.0, ge=0.0, le=20000.0, cite="§4.1.4 defend once the ball is within 2 m")
    intercept_frame: str = param("robot", choices=("robot", "field"), cite="§4.1.4 'robot' (the final rule) or "
                                 "'field' (the first one)")
    intercept_t_s: float = param(1.0, gt=0.0, le=60.0, cite="§4.1.4 t; the value (ours): the crossing point does "
                                 "not depend on t > 0, only the sign of the approach check does")
    intercept_requires_moving: bool = param(True, cite="§4.1.5 a stationary-mode ball is attacked, never blocked")
    min_approach_speed_mm_s: float = param(0.0, ge=0.0, le=20000.0, cite="§4.1.4 x_new < x; (ours) by at least "
                                           "this speed; 0 = the report")
    block_half_width_mm: float = param(800.0, gt=0.0, le=5000.0, cite="§4.1.4 |POI_y| < 800 blocks")
    squat_half_width_mm: float = param(100.0, ge=0.0, le=5000.0, cite="§4.1.4 |POI_y| <= 100 centre squat, "
                                       "> 100 dive left, < -100 dive right")
    field_post_margin_mm: float = param(300.0, ge=0.0, le=5000.0, cite="§4.1.4 first rule: posts taken as +-1000 "
                                        "on the 2011 field (+-700 posts), a 300 mm margin")
    confirm_frames: int = param(7, ge=1, le=1000, cite="§4.1.4 the same action for at least 7 frames")
    dive_distance_mm: float = param(1400.0, ge=0.0, le=20000.0, cite="§4.1.4 dive once the ball is within 1.4 m")
    squat_distance_mm: float = param(1000.0, ge=0.0, le=20000.0, cite="§4.1.4 squat once the ball is within 1 m")
    dive_hold_s: float = param(1.0, gt=0.0, le=10.0, cite="(ours) repeat the dive until the motion reports it")
    squat_hold_s: float = param(2.0, gt=0.0, le=10.0, cite="(ours) hold the squat (the rules: < 5 s extended, §4.1.4)")

    # ------------------------------------------------------------ attack (§4.1.5) and striker
    attack_distance_mm: float = param(800.0, ge=0.0, le=20000.0, cite="§4.1.5 stationary ball within 800 mm ...")
    attack_box_dx_mm: float = param(1000.0, ge=0.0, le=20000.0, cite="§4.1.5 ... or x < -2000 on the 2011 field: "
                                    "1000 mm in front of the goal line ...")
    attack_box_abs_y_mm: float = param(1500.0, ge=0.0, le=20000.0, cite="§4.1.5 ... and |y| < 1500")
    attack_exit_margin_mm: float = param(200.0, ge=0.0, le=5000.0, cite="(ours) keep attacking until 200 mm past "
                                         "either rule (hysteresis)")
    striker_behind_mm: float = param(180.0, gt=0.0, le=2000.0, cite="(ours) striker: line up this far behind the ball")
    striker_avoid_mm: float = param(300.0, gt=0.0, le=2000.0, cite="(ours) striker: go round the ball at this distance")
    striker_ball_lead_s: float = param(0.3, ge=0.0, le=5.0, cite="§6.1 the striker should use the ball's velocity; "
                                       "the lead time (ours)")
    kick_x_min_mm: float = param(80.0, ge=0.0, le=1000.0, cite="(ours) kick box: ball robot-relative x ...")
    kick_x_max_mm: float = param(260.0, ge=0.0, le=1000.0, cite="(ours) ...")
    kick_abs_y_mm: float = param(120.0, ge=0.0, le=1000.0, cite="(ours) ... and |y|")
    kick_angle_deg: float = param(15.0, ge=0.0, le=180.0, cite="(ours) striker: heading error allowed for a kick")
    goalie_kick_angle_deg: float = param(30.0, ge=0.0, le=180.0, cite="§4.1.5 the goalie's thresholds are lowered; "
                                         "the number (ours)")
    kick_loc_sd_mm: float = param(300.0, gt=0.0, le=10000.0, cite="(ours) striker: kick only if pose sd below this")
    goalie_kick_loc_sd_mm: float = param(800.0, gt=0.0, le=10000.0, cite="§4.1.5 the goalie's localisation "
                                         "threshold is lowered; the number (ours)")
    side_kick_angle_deg: float = param(60.0, ge=0.0, le=180.0, cite="(ours) side kick when the forward line-up "
                                       "needs this much more turning")
    goalie_side_kick_angle_deg: float = param(80.0, ge=0.0, le=180.0, cite="§4.1.5/§6.3 forward kicks preferred "
                                              "by the goalie; the number (ours)")
    kick_cooldown_frames: int = param(30, ge=1, le=100000, cite="(ours) one kick request, then wait this long")

    # ------------------------------------------------------------ reposition (§4.1.6)
    reposition_theta_deg: float = param(20.0, gt=0.0, le=180.0, cite="(ours) arrived = within arrive_mm and this heading")

    # ------------------------------------------------------------ stance dwell (§6.3)
    stance_dwell_s: float = param(2.0, ge=0.0, le=60.0, cite="§6.3 'wait a few seconds ... before changing its "
                                  "stance again'; (ours) 2 s")

    # ------------------------------------------------------------ penalty goalie (§4.3)
    penalty_confirm_frames: int = param(7, ge=1, le=1000, cite="§4.3 'a diving behaviour similar to that of the "
                                        "normal goalie' (7 frames; physical: 3, docs/behaviour.md)")
    penalty_dive_distance_mm: float = param(1400.0, ge=0.0, le=20000.0, cite="§4.3 as §4.1.4: within 1.4 m")
    penalty_squat_distance_mm: float = param(1000.0, ge=0.0, le=20000.0, cite="§4.3 as §4.1.4: within 1 m")
    penalty_min_speed_mm_s: float = param(0.0, ge=0.0, le=20000.0, cite="(ours) slower 'moving' balls are not a shot")
    penalty_scan_pitch_rad: float = param(-0.44, ge=-0.7, le=0.6, cite="§4.3 'scan ... with a higher pitch'; the "
                                          "angle (ours); Nao: + = down")
    penalty_lost_frames: int = param(15, ge=1, le=100000, cite="(ours) back to the scan after 0.5 s unseen (not 2 s)")

    # ------------------------------------------------------------ head (§4.1.1)
    head_height_mm: float = param(480.0, gt=0.0, le=2000.0, cite="(ours) Nao head height, for a team ball's pitch")
    top_camera_tilt_rad: float = param(0.021, ge=-1.0, le=1.0, cite="(ours) Nao top camera, 1.2 deg below the head")
    bottom_camera_tilt_rad: float = param(0.693, ge=-1.0, le=1.0, cite="(ours) Nao bottom camera, 39.7 deg below")

    def __post_init__(self) -> None:
        validate(self, "behaviour")
        for lo, hi, why in (("region_centre_deg", "region_side_deg", " (the hysteresis band)"),
                            ("camera_near_mm", "camera_far_mm", ""), ("kick_x_min_mm", "kick_x_max_mm", "")):
            a, b = getattr(self, lo), getattr(self, hi)
            if a > b:
                raise ValueError(f"behaviour.{lo} = {a:g} must not exceed behaviour.{hi} = {b:g}{why}")

    # ------------------------------------------------------------ derived from the field
    # (cached: the config is frozen, and the goalie asks for these several times a tick)
    @cached_property
    def geometry(self) -> FieldGeometry:
        return FIELDS[self.field]

    @cached_property
    def goal_line_x_mm(self) -> float:
        """Our goal line (x < 0)."""
        return self.geometry.goal_x_mm

    @cached_property
    def goal_post_y_mm(self) -> float:
        """The posts' inner edges at y = +-this."""
        return self.geometry.goal_post_y_mm

    @cached_property
    def box_depth_mm(self) -> float:
        return self.geometry.box_depth_mm

    @cached_property
    def box_half_width_mm(self) -> float:
        return self.geometry.box_width_mm / 2

    @cached_property
    def field_post_y_mm(self) -> float:
        """§4.1.4's first rule: the posts with an error margin."""
        return self.goal_post_y_mm + self.field_post_margin_mm

    @cached_property
    def centre_target_x_mm(self) -> float:
        return self.goal_line_x_mm + self.centre_target_dx_mm

    @cached_property
    def centre_target_y_mm(self) -> float:
        return 0.0

    @cached_property
    def left_target_x_mm(self) -> float:
        return self.goal_line_x_mm + self.side_target_dx_mm

    @cached_property
    def left_target_y_mm(self) -> float:
        return self.side_target_abs_y_mm

    @cached_property
    def right_target_x_mm(self) -> float:
        return self.goal_line_x_mm + self.side_target_dx_mm

    @cached_property
    def right_target_y_mm(self) -> float:
        return -self.side_target_abs_y_mm

    @cached_property
    def attack_box_x_mm(self) -> float:
        return self.goal_line_x_mm + self.attack_box_dx_mm

    @cached_property
    def target_goal_x_mm(self) -> float:
        """The opponent goal's centre, where the goalie's clearances aim (§4.1.5)."""
        return -self.goal_line_x_mm

    @cached_property
    def target_goal_y_mm(self) -> float:
        return 0.0


# The physical preset: the report's rules, with the changes the simulated body needs.
PHYSICAL_CHANGES: dict[str, object] = {
    # §4.3 / §5.2: a 3 m/s shot from the penalty spot crosses the goalie's line in ~0.58 s;
    # with the filter's few frames to call the ball moving, 7 confirmation frames leave too
    # little of the 0.5 s dive to reach 630 mm. 3 frames (0.1 s) still reject one-frame
    # glitches. See docs/behaviour.md, "Penalty goalie".
    "penalty_confirm_frames": 3,
    # §4.3 (ours): a ball slower than this is not a penalty shot (filter noise on the spot).
    "penalty_min_speed_mm_s": 150.0,
    # §6.3: after being pushed, walk back to the region target instead of never readjusting.
    "patrol_readjust_mm": 350.0,
}


def behaviour_preset(name: str = "physical") -> BehaviourConfig:
    """``"seed"``: the report as written. ``"physical"``: the report plus PHYSICAL_CHANGES."""
    if name == "seed":
        return BehaviourConfig()
    if name == "physical":
        return dataclasses.replace(BehaviourConfig(), **PHYSICAL_CHANGES)
    raise ValueError(f"unknown behaviour preset {name!r} (known: {', '.join(PRESETS)})")
