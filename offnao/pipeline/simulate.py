"""Simulating with the composed pipeline: sim2d is handed ``offnao.pipeline.step`` and a
config, never imports them (docs/architecture.md)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any, Optional, Union

from offnao.pipeline.config import DEFAULT_PRESET
from offnao.pipeline.config import preset as preset_config
from offnao.pipeline.step import PipelineConfig, step
from sim2d.config import SimConfig
from sim2d.run import ScenarioResult, run_scenario


def simulate(name: str, *, seed: int, out: Union[str, Path], preset: str = DEFAULT_PRESET,
             field: str = "spl2011", config: Optional[PipelineConfig] = None,
             sim_config: Optional[SimConfig] = None, progress: bool = False,
             background_writer: bool = False, **params: Any) -> ScenarioResult:
    """Stage scenario ``name`` with our robots running the pipeline (``config``, default the
    ``preset``); the goalie's field geometry is the simulated field's."""
    cfg = config if config is not None else preset_config(preset)
    cfg = replace(cfg, behaviour=replace(cfg.behaviour, field=field)) if cfg.behaviour.field != field else cfg
    return run_scenario(name, seed=seed, out=out, step=step, step_config=cfg, skill_config=cfg.behaviour,
                        progress=progress, preset=preset, field=field, sim_config=sim_config,
                        background_writer=background_writer, **params)
