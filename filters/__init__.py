"""offnao: filters. The report's dual-mode UKF ball model (chapter 3) and the team ball.

Public API (docs/interfaces.md, docs/filters.md):

* ``filters.config``: ``FilterConfig``, ``filter_preset(name)`` for ``"seed"`` / ``"physical"``
* ``filters.ukf``: ``UnscentedKalmanFilter`` (filterpy conventions, batched fx/hx)
* ``filters.ball``: ``BallState``, ``ball_step(state, tick, cfg) -> (state, BallEstimate)``
* ``filters.team``: ``TeamState``, ``team_step(state, tick, own, cfg) -> (state, TeamBall)``,
  ``team_packet(tick, own, state, cfg) -> TeamPacket``
"""

from filters.ball import BallState, ball_step
from filters.config import FilterConfig, filter_preset
from filters.team import TeamState, team_packet, team_step
from filters.ukf import UnscentedKalmanFilter

__all__ = ["BallState", "FilterConfig", "TeamState", "UnscentedKalmanFilter", "ball_step",
           "filter_preset", "team_packet", "team_step"]
