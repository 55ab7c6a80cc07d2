"""Every constant of the ball model and the team ball, with the report section it comes from.

``filter_preset("seed")`` is the report's filter (chapter 3 of the rUNSWift 2011 report);
``filter_preset("physical")`` (the default everywhere) is ours, calibrated against a ball
rolling with linear deceleration (docs/filters.md). Fields are plain scalars so that
``replay.config`` can load them from TOML and override them one key at a time
(``filters.mode_threshold=0.01``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

# 0.9 per update at the report's 30 Hz, expressed per second so a dropped frame changes nothing.
SEED_FRICTION_PER_S = 0.9 ** 30


@dataclass(frozen=True)
class FilterConfig:
    preset: str = "physical"                 # name of the preset these values started from

    # §3.1 Unscented Kalman Filter: van der Merwe scaled sigma points
    ukf_alpha: float = 1.0                   # §3.1 spread; 1.0 keeps every weight >= 0
    ukf_beta: float = 2.0                    # §3.1 prior knowledge (2 = Gaussian)
    ukf_kappa: float = 0.0                   # §3.1 secondary scaling

    # §3.2.1 observation: polar (distance, heading) -> Cartesian, polar noise propagated to R
    sigma_d_frac: float = 0.05               # §3.2.1 distance sigma, proportional part (x d)
    sigma_d_mm: float = 10.0                 # §3.2.1 distance sigma, constant part (mm)
    sigma_h_rad: float = 0.02                # §3.2.1 heading sigma (rad)
    head_blur_s: float = 0.03                # §3.2.4 heading sigma += this x head angular speed (rad/s), = sim2d
    r_floor_mm2: float = 1.0                 # §3.2.1 added to R's diagonal so R is never singular
    max_obs_distance_mm: float = 20000.0     # §3.2.1 farther (or <= 0, non-finite) detections rejected

    # §3.1 / §3.2.1 time update: x += v dt, velocity decays
    friction_per_s: float = 1.0              # §3.1 velocity factor per second (seed: 0.9 per 30 Hz frame)
    decel_mm_s2: float = 400.0               # §3.1 linear rolling deceleration (physical model)
    q_acc_mm2_s3: float = 250000.0           # §3.1 white-noise acceleration density, moving mode (swept)
    q_stat_mm2_s: float = 400.0              # §3.2.2 position random walk, stationary mode
    init_vel_var_mm2_s2: float = 1000000.0   # §3.2.2 velocity variance when the moving mode starts
    max_dt_s: float = 5.0                    # §3.1 longest single time update (longer gaps are capped)

    # §3.2.2 dual mode: w = v^T Sigma_v^-1 v
    mode_threshold: float = 4.0              # §3.2.2 moving when w exceeds this (report: 3.5e-3;
                                             #   4.0 calibrated, docs/filters.md "Calibration")
    mode_exit_ratio: float = 0.5             # §3.2.2 hysteresis: back to stationary when w < ratio x threshold
    mode_min_dwell_s: float = 0.1            # §3.2.2 minimum time in a mode before switching

    # lost and found (§3.2.2): gate on the innovation's squared Mahalanobis distance
    gate_chi2: float = 30.0                  # §3.2.2 2-dof chi-square gate (p ~ 3e-7 for a good fit)
    gate_reinit_frames: int = 2              # §3.2.2 consecutive outliers that re-initialise a mode
                                             #   (ours: they must also agree with each other, below)
    outlier_agree_speed_mm_s: float = 3000.0 # (ours) two outliers agree when within gate_chi2 of each
                                             #   other, allowing the ball this speed in between (a kick)
    lost_reinit_frames: int = 30             # §3.2.2 lost and found (ours: the number): after this many
                                             #   frames without an accepted detection, the next one
                                             #   re-initialises both modes, ungated (1 s at 30 Hz)
    lost_reinit_var_mm2: float = 1000000.0   # §3.2.2 lost and found (ours): a mode whose position
                                             #   variance (trace / 2) exceeds this re-initialises at the
                                             #   next detection instead of updating (sigma 1 m)
    hold_unconfirmed: bool = True            # §3.2.2 (ours): while stationary, a detection the stationary
                                             #   mode gates out is not applied to the moving mode either
                                             #   until a second, agreeing one confirms it (one false
                                             #   positive cannot create a velocity)

    # §3.2.3 odometry
    odometry_compensation: bool = True       # §3.2.3 move the ball by the change in odometry
    odo_trans_frac: float = 0.1              # §3.2.3 translation sigma per mm walked
    odo_turn_frac: float = 0.1               # §3.2.3 turn sigma per rad turned

    # §3.2.4 head pitch and yaw
    head_compensation: bool = True           # §3.2.4 inflate by head motion (and blur in R)
    head_yaw_gain: float = 0.5               # §3.2.4 heading sigma added per rad of head-yaw change
    head_pitch_gain: float = 0.5             # §3.2.4 relative distance sigma per rad of pitch change

    # §3.2.3 / §3.2.4 context (ours): while fallen, getting up or diving (tick.motion.stance) the
    # camera looks anywhere and odometry slips: detections are not used, position variance grows
    unstable_stances: str = "fallen,getup,dive_left,dive_right"   # comma-separated stances
    unstable_var_mm2_s: float = 250000.0     # position variance added per second while unstable

    # §3.2.5 team ball
    team_max_age_s: float = 2.0              # §3.2.5 packets older than this are ignored
    team_age_var_mm2_s: float = 250000.0     # §3.2.5 variance added per second of packet age
    team_min_var_mm2: float = 1.0            # §3.2.5 floor on any contributor's variance
    team_invalid_var_mm2: float = 1.0e12     # §3.2.5 variance sent when there is no ball estimate


def filter_preset(name: str = "physical") -> FilterConfig:
    """The ``seed`` (report) or ``physical`` (ours, default) filter configuration."""
    if name == "physical":
        return FilterConfig()
    if name == "seed":
        return replace(
            FilterConfig(),
            preset="seed",
            ukf_alpha=0.5,                   # §3.1 sigma points at 1 standard deviation (n = 4)
            friction_per_s=SEED_FRICTION_PER_S,
            decel_mm_s2=0.0,
            mode_threshold=3.5e-3,           # §3.2.2 "a weighting greater than 3.5e-3"
            mode_exit_ratio=1.0,             # the report had no hysteresis ...
            mode_min_dwell_s=0.0,            # ... and no dwell
            # lost and found (§3.2.2; the report gives no numbers): the same fixes as physical (ours)
            gate_reinit_frames=2,            # §3.2.2 consecutive agreeing outliers re-initialise
            outlier_agree_speed_mm_s=3000.0, # (ours) outliers agree allowing a kicked ball
            lost_reinit_frames=30,           # §3.2.2 lost and found (ours): 1 s unseen
            lost_reinit_var_mm2=1000000.0,   # §3.2.2 lost and found (ours): sigma 1 m
            hold_unconfirmed=True,           # §3.2.2 (ours): one false positive cannot create a velocity
        )
    raise ValueError(f"unknown filter preset {name!r} (known: physical, seed)")
