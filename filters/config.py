"""Every constant of the ball model and the team ball: default, allowed range, source.

``filter_preset("seed")`` is the report's filter (chapter 3 of the rUNSWift 2011 report,
../shared/seed); ``filter_preset("physical")`` is ours, calibrated against a ball rolling
with linear deceleration, and ``filter_preset("imm")`` (the pipeline's default,
``offnao.pipeline.config.DEFAULT_PRESET``) runs the IMM over the same models (docs/filters.md). Fields are
plain scalars so that ``offnao.pipeline.config`` can load them from TOML and override them
one key at a time (``filters.mode_threshold=0.01``); each is declared with
``replay.core.params.param`` and validated as a whole when the config is built.

A cite of "§N" means the report gives that number (or the rule it parametrises); "(ours)"
means the report gives no number and says why we chose this one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

from replay.core.params import param, validate

# 0.9 per update at the report's 30 Hz, expressed per second so a dropped frame changes nothing.
SEED_FRICTION_PER_S = 0.9 ** 30
STANCES = ("stand", "walk", "sit", "tall", "squat", "dive_left", "dive_right", "fallen", "getup", "kick")
PRESETS = ("physical", "seed", "imm")


@dataclass(frozen=True)
class FilterConfig:
    preset: str = "physical"                 # the preset these values started from (a label, not a knob)
    model: str = param("dual", choices=("dual", "imm"), cite="§3.2.2 'dual': the report's two modes chosen by "
                       "the w rule; 'imm' (ours): an interacting multiple model filter over the same two models")

    # §3.1 Unscented Kalman Filter: van der Merwe scaled sigma points
    ukf_alpha: float = param(1.0, ge=1e-3, le=10.0, cite="§3.1 spread of the sigma points (seed 0.5: "
                             "the report's 1 standard deviation for n = 4); 1.0 (ours) keeps every weight >= 0")
    ukf_beta: float = param(2.0, ge=0.0, le=10.0, cite="(ours) 2 = Gaussian prior, the usual value")
    ukf_kappa: float = param(0.0, gt=-2.0, le=100.0, cite="(ours) secondary scaling, the usual 0")

    # §3.2.1 observation: polar (distance, heading) -> Cartesian, polar noise propagated to R
    sigma_d_frac: float = param(0.05, ge=0.0, le=1.0, cite="(ours) distance sigma per mm of distance: "
                                "the simulator's vision model (docs/sim2d.md); the report gives none")
    sigma_d_mm: float = param(10.0, ge=0.0, le=10000.0, cite="(ours) constant part of the distance sigma, as above")
    sigma_h_rad: float = param(0.02, ge=0.0, le=1.0, cite="(ours) heading sigma, as above")
    head_blur_s: float = param(0.03, ge=0.0, le=1.0, cite="§3.2.4 blur during head scans; the number (ours) "
                               "is the simulator's: heading sigma += this x head angular speed")
    r_floor_mm2: float = param(1.0, gt=0.0, le=1.0e6, cite="(ours) added to R's diagonal so R is never singular")
    max_obs_distance_mm: float = param(20000.0, gt=0.0, le=1.0e13, cite="(ours) farther detections are not a ball "
                                       "on an SPL field")

    # §3.1 / §3.2.1 time update: x += v dt, velocity decays
    friction_per_s: float = param(1.0, gt=0.0, le=1.0, cite="§3.1 velocity factor (seed: 0.9 per 30 Hz frame); "
                                  "physical 1.0 (ours): linear deceleration instead")
    decel_mm_s2: float = param(400.0, ge=0.0, le=1.0e5, cite="(ours) rolling deceleration, measured on the "
                               "simulator's ball (docs/filters.md)")
    q_acc_mm2_s3: float = param(250000.0, ge=0.0, le=1.0e9, cite="(ours) white-noise acceleration density of the "
                                "moving mode, swept (docs/filters.md)")
    q_stat_mm2_s: float = param(400.0, ge=0.0, le=1.0e9, cite="(ours) position random walk of the stationary mode")
    init_vel_var_mm2_s2: float = param(1000000.0, gt=0.0, le=1.0e10, cite="(ours) velocity variance when the "
                                       "moving mode starts (sigma 1 m/s)")
    max_dt_s: float = param(5.0, ge=1e-3, le=60.0, cite="(ours) longest single time update; longer gaps are capped")

    # §3.2.2 dual mode: w = v^T Sigma_v^-1 v
    mode_threshold: float = param(4.0, gt=0.0, le=1.0e12, cite="§3.2.2 moving when w exceeds this (the report's "
                                  "3.5e-3 is the seed preset); 4.0 (ours) calibrated by ROC, docs/filters.md")
    mode_exit_ratio: float = param(0.5, gt=0.0, le=1.0, cite="(ours) hysteresis: back to stationary when "
                                   "w < ratio x threshold (the report has none: seed 1.0)")
    mode_min_dwell_s: float = param(0.1, ge=0.0, le=10.0, cite="(ours) minimum time in a mode before switching "
                                    "(seed 0: the report has none)")

    # being unseen is not evidence of stopping (ours; docs/filters.md "Unseen is not stopped")
    unseen_hold: bool = param(True, cite="(ours) while no mode uses a detection the w rule is not applied: a "
                              "moving ball stays moving until the moving model's predicted speed is under "
                              "stopped_mm_s, then stops there (seed False: the report's w decays while unseen)")
    stopped_mm_s: float = param(50.0, ge=0.0, le=5000.0, cite="(ours) the speed under which the moving model's "
                                "ball has stopped under the rolling deceleration")
    kickoff_placement: bool = param(True, cite="(ours) when the game enters 'set' (normal phase) the ball is on the "
                                    "centre mark (SPL rules), seen or not: both modes start there, stationary "
                                    "(seed False)")
    placement_sd_mm: float = param(100.0, gt=0.0, le=10000.0, cite="(ours) how far from the mark a referee "
                                   "places the ball, added to the pose's uncertainty")
    reinit_velocity: bool = param(True, cite="(ours) a mode re-initialised by agreeing outliers starts with their "
                                  "two-point velocity, and the w rule applies at once (seed False: v = 0)")

    # the IMM (model = "imm", ours; docs/filters.md "The IMM"): Markov mode transitions per second
    imm_kick_rate_per_s: float = param(0.5, gt=0.0, le=100.0, cite="(ours) stationary -> moving rate: "
                                       "how often a still ball is kicked")
    imm_stop_rate_per_s: float = param(0.5, gt=0.0, le=100.0, cite="(ours) moving -> stationary rate of a ball "
                                       "that still rolls (an obstacle stops it)")
    imm_stopped_rate_per_s: float = param(10.0, gt=0.0, le=1000.0, cite="(ours) moving -> stationary rate once the "
                                          "moving model's predicted speed is under stopped_mm_s (it has rolled out)")
    imm_own_kick_rate_per_s: float = param(20.0, gt=0.0, le=1000.0, cite="(ours) stationary -> moving rate while "
                                           "the robot itself kicks a ball within imm_own_kick_reach_mm (its stance "
                                           "'kick'; cf. §2.1.2, B-Human's clipped balls)")
    imm_own_kick_reach_mm: float = param(500.0, ge=0.0, le=5000.0, cite="(ours) a ball this close may be the one "
                                         "the robot is kicking")
    imm_near_kick_rate_per_s: float = param(5.0, gt=0.0, le=1000.0, cite="(ours) stationary -> moving rate while "
                                            "the ball is within imm_near_reach_mm of a teammate (its position "
                                            "from its last team packet) or of a robot the camera saw: a ball at "
                                            "a robot's feet is the one about to be kicked or pushed "
                                            "(docs/filters.md, 'Robots at the ball', 'Robots the camera sees': "
                                            "recall 83.4 -> 86.0 -> 90.4 % on the validation matches)")
    imm_near_reach_mm: float = param(300.0, ge=0.0, le=5000.0, cite="(ours) how close to a robot's centre the "
                                     "ball counts as at its feet (a Nao's feet reach ~200 mm ahead)")
    imm_seen_robot_age_s: float = param(0.2, ge=0.0, le=10.0, cite="(ours) a robot the camera saw "
                                        "(VisionRobots) counts for imm_near_kick_rate_per_s while its detection "
                                        "is younger than this (6 frames at 30 Hz; held in the robot frame it was "
                                        "seen in; 0 switches the rule off): robots beside the ball are mostly "
                                        "opponents, which send no packets (docs/filters.md, 'Robots the camera "
                                        "sees')")
    imm_mate_age_s: float = param(1.0, gt=0.0, le=60.0, cite="(ours) a teammate's position is used until its "
                                  "packet is this old (5 packets at the simulator's 5 Hz)")
    imm_kick_sd_mm_s: float = param(1500.0, gt=0.0, le=20000.0, cite="(ours) the stationary model's velocity "
                                    "sd: the speed a kick may give it (its mean velocity stays 0)")
    imm_clutter_per_m2: float = param(5.0e-4, ge=1.0e-12, le=1.0e6, cite="(ours) false positives per m^2 per frame "
                                      "where the ball may be: the simulator's 0.3 % of frames spread over ~1 rad "
                                      "x 0.3-3 m, ~5e-4 at 2 m (docs/sim2d.md); a detection less likely the ball "
                                      "than one of these is an outlier")
    imm_moving_above: float = param(0.5, gt=0.0, lt=1.0, cite="(ours) report 'moving' when P(moving) exceeds this "
                                    "(0.5: the more probable model)")
    imm_combined_position: bool = param(True, cite="(ours) report the IMM's combined (probability-weighted) "
                                        "position, not the more probable model's; the velocity is the reported mode's")

    # lost and found: gating on the innovation's squared Mahalanobis distance (the report has none)
    gate_chi2: float = param(30.0, gt=0.0, le=1.0e6, cite="(ours) 2-dof chi-square gate (p ~ 3e-7 for a good fit)")
    gate_reinit_frames: int = param(2, ge=1, le=1000, cite="(ours) consecutive agreeing outliers that "
                                    "re-initialise a mode (a kick, or a ball moved by hand)")
    outlier_agree_speed_mm_s: float = param(3000.0, ge=0.0, le=1.0e5, cite="(ours) two outliers agree when within "
                                            "gate_chi2 of each other, the ball allowed this speed in between")
    lost_reinit_frames: int = param(30, ge=1, le=1_000_000, cite="(ours) after this many frames without an "
                                    "accepted detection, the next one re-initialises both modes (1 s at 30 Hz)")
    lost_reinit_var_mm2: float = param(1000000.0, gt=0.0, le=1.0e12, cite="(ours) a mode whose position "
                                       "variance (trace / 2) exceeds this re-initialises at the next detection")
    hold_unconfirmed: bool = param(True, cite="(ours) while stationary, a detection the stationary mode gates out "
                                   "reaches the moving mode only once a second, agreeing one confirms it")

    # §3.2.3 odometry
    odometry_compensation: bool = param(True, cite="§3.2.3 move the ball by the change in odometry")
    odo_trans_frac: float = param(0.1, ge=0.0, le=10.0, cite="§3.2.3 'the variance in odometry'; the number "
                                  "(ours): translation sigma per mm walked")
    odo_turn_frac: float = param(0.1, ge=0.0, le=10.0, cite="§3.2.3 as above (ours): turn sigma per rad turned")

    # §3.2.4 head pitch and yaw
    head_compensation: bool = param(True, cite="§3.2.4 inflate by the head's motion (and blur in R)")
    head_yaw_gain: float = param(0.5, ge=0.0, le=100.0, cite="§3.2.4; the number (ours): heading sigma added per "
                                 "rad of head-yaw change")
    head_pitch_gain: float = param(0.5, ge=0.0, le=100.0, cite="§3.2.4; the number (ours): relative distance "
                                   "sigma per rad of head-pitch change")

    # while fallen, getting up or diving the camera looks anywhere and odometry slips (ours)
    unstable_stances: str = param("fallen,getup,dive_left,dive_right", subset=STANCES,
                                  cite="(ours) stances whose detections are distrusted: used with the distance "
                                       "sigma widened by unstable_sd_frac, or not at all when it is 0 (comma-separated)")
    unstable_sd_frac: float = param(0.1, ge=0.0, le=100.0, cite="(ours) an unstable robot's detections are used "
                                    "with this x distance added to the distance sigma (a dive's low camera reads "
                                    "up to 1.76 x the distance, docs/sim2d.md); 0: not used (seed)")
    unstable_var_mm2_s: float = param(250000.0, ge=0.0, le=1.0e10, cite="(ours) position variance added per "
                                      "second while unstable")

    # §3.2.5 team ball
    team_max_age_s: float = param(2.0, gt=0.0, le=3600.0, cite="(ours) teammates' packets older than this are "
                                  "ignored (§3.2.5 gives no age)")
    team_age_var_mm2_s: float = param(250000.0, ge=0.0, le=1.0e10, cite="(ours) variance added per second of a "
                                      "packet's age, and of the own ball's time unseen")
    team_min_var_mm2: float = param(1.0, gt=0.0, le=1.0e6, cite="(ours) floor on any contributor's variance, so "
                                    "the §3.2.5 weights stay finite")
    team_invalid_var_mm2: float = param(1.0e12, gt=1.0e6, le=1.0e15, cite="(ours) the variance sent when there "
                                        "is no ball estimate")

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"unknown filter preset label {self.preset!r}")
        validate(self, "filters")

    def stances_unstable(self) -> frozenset[str]:
        return self._stances

    # derived values the filters ask for every tick (cached: the config is frozen)
    @cached_property
    def _stances(self) -> frozenset[str]:
        return frozenset(s for s in self.unstable_stances.split(",") if s)

    @cached_property
    def imm_clutter_log_per_mm2(self) -> float:
        """log of ``imm_clutter_per_m2`` per mm^2: the IMM gate's false-positive density."""
        return math.log(self.imm_clutter_per_m2) + math.log(1e-6)


def filter_preset(name: str = "physical") -> FilterConfig:
    """The ``seed`` (report) or ``physical`` (ours, default) filter configuration."""
    if name == "physical":
        return FilterConfig()
    if name == "seed":
        return replace(
            FilterConfig(),
            preset="seed",
            ukf_alpha=0.5,                   # §3.1 sigma points at 1 standard deviation (n = 4)
            friction_per_s=SEED_FRICTION_PER_S,   # §3.1 "simply set to a constant of 0.9"
            decel_mm_s2=0.0,                 # §3.1 friction only
            mode_threshold=3.5e-3,           # §3.2.2 "a weighting greater than 3.5e-3"
            mode_exit_ratio=1.0,             # the report had no hysteresis ...
            mode_min_dwell_s=0.0,            # ... and no dwell
            unstable_sd_frac=0.0,            # (ours, as before) an unstable robot's detections are ignored
            unseen_hold=False,               # §3.2.2 w decays while unseen (the weakness the issue names)
            kickoff_placement=False,
            reinit_velocity=False,
            # the lost-and-found gating is ours in both presets: the report gives no rule
        )
    if name == "imm":
        return replace(FilterConfig(), preset="imm", model="imm")
    raise ValueError(f"unknown filter preset {name!r} (known: {', '.join(PRESETS)})")
