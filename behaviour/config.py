"""Every behaviour threshold in one frozen object, each commented with its report section.

The report is ../shared/seed/000_0015c6dc47b54c22.txt (chapter 4). Numbers the report gives
are the defaults; numbers it leaves open are marked "(ours)" and explained in
docs/behaviour.md. `behaviour_preset("seed")` is the report as written;
`behaviour_preset("physical")` (the default elsewhere) changes only the fields listed in
`PHYSICAL_CHANGES`, each for a documented reason. Override a field with
`dataclasses.replace(cfg, name=value)` (replay/config.py does this for `behaviour.NAME=VALUE`).

Units: mm, mm/s, seconds, radians (angles the report gives in degrees are stored in degrees
where the name says `_deg`), frames (camera frames, 30 per second).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class BehaviourConfig:
    field: str = "spl2011"                 # §4.1.2/§4.1.4 (ours): the field geometry preset the goal is on
    # ------------------------------------------------------------ field (§4.1.2, §4.1.4)
    goal_line_x_mm: float = -3000.0        # §4.1.2/§4.1.4: "the goal is set at -3000"
    goal_post_y_mm: float = 700.0          # 2011 SPL goal 1400 mm wide (§5.2): posts at +-700
    box_depth_mm: float = 600.0            # §4.1.6 goal box (2011 field), from the goal line
    box_half_width_mm: float = 1100.0      # §4.1.6 goal box half width (2011 field)
    box_margin_mm: float = 150.0           # §4.1.6 (ours): "left the box" = outside by this much

    # ------------------------------------------------------------ find / track ball (§4.1.1)
    ball_lost_frames: int = 60             # §4.1.1 (ours): own ball lost after this many unseen frames (2 s)
    find_bottom_scan_s: float = 2.0        # §4.1.1 (ours): head scan with the bottom camera first ...
    find_top_scan_s: float = 2.0           # §4.1.1 (ours): ... then with the top camera, then oscillate
    find_osc_amplitude_deg: float = 60.0   # §4.1.1: oscillate by own heading, "an angle of 60 degrees"
    find_osc_tolerance_rad: float = 0.1    # §4.1.1 (ours): reverse this close to the +-amplitude
    far_half_x_mm: float = 0.0             # §4.1.1/§4.1.2: ball field x >= this is "the far half"
    camera_near_mm: float = 800.0          # §4.3/§6.3 (ours): switch to the bottom camera below this ...
    camera_far_mm: float = 1200.0          # §4.3/§6.3 (ours): back to the top camera above this

    # ------------------------------------------------------------ patrol (§4.1.2)
    region_side_deg: float = 38.0          # §4.1.2: left above 38 deg, right below -38 deg
    region_centre_deg: float = 33.0        # §4.1.2: centre within +-33 deg (5 deg hysteresis band)
    left_target_x_mm: float = -2670.0      # §4.1.2 left region target
    left_target_y_mm: float = 520.0        # §4.1.2
    centre_target_x_mm: float = -2600.0    # §4.1.2 centre region target (40 cm off the line)
    centre_target_y_mm: float = 0.0        # §4.1.2
    right_target_x_mm: float = -2670.0     # §4.1.2 right region target
    right_target_y_mm: float = -520.0      # §4.1.2
    arrive_mm: float = 100.0               # §4.1.2: within 10 cm the current region is updated
    face_ball_deg: float = 45.0            # §4.1.2: turn to the ball only past 45 deg relative
    face_ball_done_deg: float = 10.0       # §4.1.2 (ours): ... and keep turning until within this
    patrol_readjust_mm: float = 0.0        # §6.3 (ours): re-walk if this far off target; 0 = never (report)

    # ------------------------------------------------------------ localise (§4.1.3)
    localised_pos_sd_mm: float = 300.0     # §4.1.3 footnote 1 (ours): sqrt(var_x + var_y) below this ...
    localised_theta_sd_rad: float = 0.3    # §4.1.3 (ours): ... and sqrt(var_theta) below this (17 deg)
    seen_while_frames: int = 30            # §4.1.3 (ours): "seen the ball for a while" = 30 frames in a row
    not_seen_while_frames: int = 90        # §4.1.3 (ours): "not seen the ball for a while" = 90 frames unseen
    stationary_sure_frames: int = 15       # §4.1.3 (ours): "sure the ball is not moving" = stationary 15 frames
    rescan_s: float = 10.0                 # §4.1.3 rule 2: 10 seconds since the last scan
    localise_scan_s: float = 4.0           # §4.1.3 (ours): a scan ends when localised or after this long
    localise_side_yaw_rad: float = 1.0     # §4.1.3 (ours): head yaw hint for the side looked at first

    # ------------------------------------------------------------ defend (§4.1.4)
    defend_distance_mm: float = 2000.0     # §4.1.4: defend once the ball is within 2 m
    intercept_frame: str = "robot"         # §4.1.4: "robot" (the final rule) or "field" (the first one)
    intercept_t_s: float = 1.0             # §4.1.4 t (ours): POI does not depend on t > 0, see docs
    intercept_requires_moving: bool = True # §4.1.5: a stationary-mode ball is never blocked
    min_approach_speed_mm_s: float = 0.0   # §4.1.4 (ours): x_new < x by at least this speed; 0 = report
    block_half_width_mm: float = 800.0     # §4.1.4: |POI_y| < 800 blocks (dive reach plus margin)
    squat_half_width_mm: float = 100.0     # §4.1.4: |POI_y| <= 100 centre squat, > 100 left, < -100 right
    field_post_y_mm: float = 1000.0        # §4.1.4 first rule: posts taken as +-1000 for the error margin
    confirm_frames: int = 7                # §4.1.4: the same action 7 frames in a row before acting
    dive_distance_mm: float = 1400.0       # §4.1.4: dive only when the ball is within 1.4 m
    squat_distance_mm: float = 1000.0      # §4.1.4: squat only when the ball is within 1 m
    dive_hold_s: float = 1.0               # §4.1.4 (ours): repeat the dive until motion reports it
    squat_hold_s: float = 2.0              # §4.1.4 (ours): hold the squat (rules: < 5 s extended)

    # ------------------------------------------------------------ attack (§4.1.5) and striker
    attack_distance_mm: float = 800.0      # §4.1.5: stationary ball within 800 mm (robot relative) ...
    attack_box_x_mm: float = -2000.0       # §4.1.5: ... or ball field x < -2000 ...
    attack_box_abs_y_mm: float = 1500.0    # §4.1.5: ... and |y| < 1500
    attack_exit_margin_mm: float = 200.0   # §4.1.5 (ours): keep attacking until 200 mm past either rule
    target_goal_x_mm: float = 3000.0       # §4.1.5: the striker aims at the opponent goal centre
    target_goal_y_mm: float = 0.0          # §4.1.5
    striker_behind_mm: float = 180.0       # §4.1.5 striker (ours): line up this far behind the ball
    striker_avoid_mm: float = 300.0        # §4.1.5 striker (ours): go round the ball at this distance
    striker_ball_lead_s: float = 0.3       # §6.1: the striker uses the ball's velocity (lead time)
    kick_x_min_mm: float = 80.0            # §4.1.5 striker (ours): kick box, ball robot-relative x ...
    kick_x_max_mm: float = 260.0           # §4.1.5 striker (ours)
    kick_abs_y_mm: float = 120.0           # §4.1.5 striker (ours): ... and |y|
    kick_angle_deg: float = 15.0           # §4.1.5 striker (ours): heading error allowed for a kick
    goalie_kick_angle_deg: float = 30.0    # §4.1.5: the goalie's lowered thresholds for kicking ...
    kick_loc_sd_mm: float = 300.0          # §4.1.5 striker (ours): kick only if pose sd below this
    goalie_kick_loc_sd_mm: float = 800.0   # §4.1.5: ... its localisation threshold is lowered
    side_kick_angle_deg: float = 60.0      # §4.1.5 striker (ours): side kick when the forward line-up is this far off
    goalie_side_kick_angle_deg: float = 80.0   # §4.1.5/§6.3: forward kick preferred by the goalie (max saving is 90)
    kick_cooldown_frames: int = 30         # §4.1.5 striker (ours): one kick request, then wait this long

    # ------------------------------------------------------------ reposition (§4.1.6)
    reposition_theta_deg: float = 20.0     # §4.1.6 (ours): arrived = within arrive_mm and this heading

    # ------------------------------------------------------------ stance dwell (§6.3)
    stance_dwell_s: float = 2.0            # §6.3: wait "a few seconds" between stance changes

    # ------------------------------------------------------------ penalty goalie (§4.3)
    penalty_confirm_frames: int = 7        # §4.3 "the same rule" (physical: 3, see docs)
    penalty_dive_distance_mm: float = 1400.0  # §4.3 same rule as §4.1.4
    penalty_squat_distance_mm: float = 1000.0  # §4.3 same rule as §4.1.4
    penalty_min_speed_mm_s: float = 0.0    # §4.3 (ours): ignore slower "moving" balls (false kicks)
    penalty_scan_pitch_rad: float = -0.44  # §4.3: scan with a higher pitch to see the penalty spot (Nao: + = down)
    penalty_lost_frames: int = 15          # §4.3 (ours): back to the scan after 0.5 s unseen (not 2 s)

    # ------------------------------------------------------------ head (§4.1.1)
    head_height_mm: float = 480.0          # §4.1.1 (ours): for the pitch hint when pointing at a team ball
    top_camera_tilt_rad: float = 0.021     # §4.1.1 (ours): Nao top camera 1.2 deg below the head axis
    bottom_camera_tilt_rad: float = 0.693  # §4.3 (ours): Nao bottom camera 39.7 deg below (pitch = ray - tilt)

    def __post_init__(self) -> None:
        if self.intercept_frame not in ("robot", "field"):
            raise ValueError(f"intercept_frame must be 'robot' or 'field', not {self.intercept_frame!r}")
        if self.region_centre_deg > self.region_side_deg:
            raise ValueError("region_centre_deg must not exceed region_side_deg (hysteresis band)")
        if self.camera_near_mm > self.camera_far_mm:
            raise ValueError("camera_near_mm must not exceed camera_far_mm")
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f"{f.name} must be finite, not {v!r}")
            if f.name.endswith("_frames") and v < 1:
                raise ValueError(f"{f.name} must be at least 1, not {v!r}")


# The physical preset: the report's rules, with the changes needed by the simulated body.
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
    """`"seed"`: the report as written. `"physical"`: the report plus PHYSICAL_CHANGES."""
    if name == "seed":
        return BehaviourConfig()
    if name == "physical":
        return dataclasses.replace(BehaviourConfig(), **PHYSICAL_CHANGES)
    raise ValueError(f"unknown behaviour preset {name!r} (known: seed, physical)")
