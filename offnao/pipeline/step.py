"""The composed per-robot pipeline: ball model -> team ball -> goalie behaviour.

A pure function of (state, tick, config). The simulator calls it online; the replayer calls
it again from the logged inputs; with the same config both produce the same outputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

import msgspec

from behaviour.config import BehaviourConfig, behaviour_preset
from behaviour.goalie import goalie_step
from filters.ball import ball_step
from filters.config import FilterConfig, filter_preset
from filters.team import team_packet, team_step
from replay.core.outputs import Outputs
from replay.core.tick import Tick


@dataclass(frozen=True)
class PipelineConfig:
    """The default is the ``imm`` preset (offnao.pipeline.config.DEFAULT_PRESET): the IMM ball
    model, won on ``offnao eval match`` (docs/filters.md), with the physical goalie."""
    filters: FilterConfig = field(default_factory=lambda: filter_preset("imm"))
    behaviour: BehaviourConfig = field(default_factory=lambda: behaviour_preset("physical"))


class PipelineState(msgspec.Struct, frozen=True):
    ball: Any = None
    team: Any = None
    goalie: Any = None


def step(state: Optional[PipelineState], tick: Tick, cfg: PipelineConfig) -> tuple[PipelineState, Outputs]:
    state = state or PipelineState()
    ball_state, ball = ball_step(state.ball, tick, cfg.filters)
    team_state, team_ball = team_step(state.team, tick, ball, cfg.filters)
    packet = team_packet(tick, ball, team_state, cfg.filters)
    goalie_state, decision = state.goalie, None
    if tick.role == "goalie":
        goalie_state, decision = goalie_step(state.goalie, tick, ball, team_ball, cfg.behaviour)
    return PipelineState(ball_state, team_state, goalie_state), Outputs(ball, team_ball, packet, decision)
