"""The composed pipeline (ball model -> team ball -> goalie) and its configuration.

    from offnao.pipeline import load_config, open_replay
    for res in open_replay("out/penalty.mcap", load_config("physical")):
        ...
"""

from __future__ import annotations

from typing import Any, Optional

from offnao.pipeline.config import load_config, preset
from offnao.pipeline.step import PipelineConfig, PipelineState, step
from replay.loop.replayer import Replayer


def open_replay(path: Any, config: Optional[PipelineConfig] = None, **kw: Any) -> Replayer:
    """A Replayer of ``path`` running the composed pipeline with ``config`` (default physical)."""
    return Replayer(path, step, config if config is not None else PipelineConfig(), **kw)


def replay_all(path: Any, config: Optional[PipelineConfig] = None, **kw: Any) -> list:
    """Every result of a (small) log, in a list. For notebooks and tests."""
    return list(open_replay(path, config, **kw))


__all__ = ["PipelineConfig", "PipelineState", "Replayer", "load_config", "open_replay", "preset", "replay_all", "step"]
