"""``run_scenario``: stage a scenario into an offnao log and return its outcomes."""

from __future__ import annotations

import json
import signal
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Optional, Union

from behaviour.config import BehaviourConfig
from sim2d.config import SimConfig, with_overrides
from sim2d.engine import Simulation
from sim2d.recorder import Recorder
from sim2d.scenarios import PARAMS, SCENARIOS, expected_frames

StepFn = Callable[[Any, Any, Any], Any]


def _no_step(state: Any, tick: Any, config: Any) -> Any:
    raise RuntimeError("this scenario runs no pipeline")


@dataclass
class ScenarioResult:
    name: str
    seed: int
    params: dict[str, Any]
    log: str
    trials: list[dict]
    summary: dict[str, Any]
    frames: int = 0
    sim_seconds: float = 0.0
    wall_seconds: float = 0.0
    messages: int = 0
    interrupted: bool = False
    signum: int = 0                     # the signal that interrupted it (2 SIGINT, 15 SIGTERM)
    preset: str = "physical"
    field: str = "spl2011"

    def summary_line(self) -> str:
        text = SCENARIOS[self.name].line(self.summary) if self.trials else f"{self.name}: no trials"
        speed = self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else 0.0
        tail = " (interrupted)" if self.interrupted else ""
        return (f"{text}; {self.sim_seconds:.0f} s simulated in {self.wall_seconds:.1f} s "
                f"({speed:.0f}x real time), {self.messages} messages -> {self.log}{tail}")

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self), default=float))


class _Stopped(KeyboardInterrupt):
    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


class _Deferred:
    """While a scenario runs, SIGINT, SIGTERM and SIGHUP only set a flag, acted on at the
    next frame boundary: a signal in the middle of writing a record would leave a log that
    ends in half a record (the main thread only; elsewhere signals behave as before)."""

    SIGNALS = tuple(s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM", "SIGHUP")) if s is not None)

    def __init__(self) -> None:
        self.signum = 0
        self._old: dict = {}

    def _set(self, signum, _frame) -> None:
        self.signum = self.signum or signum

    def __enter__(self) -> "_Deferred":
        for s in self.SIGNALS:
            try:
                old = signal.getsignal(s)
                if old is signal.SIG_IGN:        # an ignored signal stays ignored
                    continue
                signal.signal(s, self._set)
                self._old[s] = old
            except (ValueError, OSError):        # not the main thread
                pass
        return self

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)


def run_scenario(name: str, *, seed: int, out: Union[str, Path], step: Optional[StepFn],
                 step_config: Any, skill_config: Optional[BehaviourConfig] = None,
                 progress: bool = False, preset: str = "physical", field: str = "spl2011",
                 sim_config: Optional[SimConfig] = None, background_writer: bool = False,
                 **params: Any) -> ScenarioResult:
    """Run scenario ``name`` (penalty: shots; patrol: trials; squat: variant; teamball:
    seconds; match: minutes) with our robots running ``step(state, tick, step_config)``.

    The simulator never chooses the step: it is handed one (``offnao.pipeline.simulate``
    hands it the composed pipeline). ``skill_config`` drives the scripted players' striker
    skill (default ``BehaviourConfig()``); ``preset`` is only recorded in the log's metadata.
    ``sim_config`` overrides the world/sensor model (its field is replaced by ``field``).
    The squat scenario runs no pipeline (``step`` may be None). Ctrl-C stops the run and
    still closes the log. ``background_writer`` writes the log in a second process
    (``sim2d.recorder.Recorder``); the wall time counts from before it starts."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r} (known: {', '.join(SCENARIOS)})")
    allowed = PARAMS[name]
    bad = set(params) - set(allowed)
    if bad:
        raise ValueError(f"scenario {name!r} takes {', '.join(allowed)}, not {', '.join(sorted(bad))}")
    p = {**allowed, **params}
    cfg = with_overrides(sim_config or SimConfig(), field=field)
    if step is None and name != "squat":
        raise ValueError(f"scenario {name!r} needs a pipeline step")
    meta = {"source": "sim2d", "scenario": name, "seed": str(seed), "preset": preset, "field": field,
            "params": json.dumps(p, sort_keys=True)}
    stop = _Deferred()
    with stop:                                 # from the log's first byte to its last
        return _staged(name, p, seed, out, meta, cfg, step, step_config, skill_config, progress, preset,
                       field, stop, background_writer)


def _staged(name, p, seed, out, meta, cfg, step, step_config, skill_config, progress, preset, field,
            stop: "_Deferred", background_writer: bool = False) -> ScenarioResult:
    t0 = time.perf_counter()
    rec = Recorder(out, metadata=meta, background=background_writer)
    try:
        sim = Simulation(cfg, step or _no_step, step_config, rec, seed, skill_config=skill_config)
    except BaseException:                      # e.g. a seed numpy refuses: no log, the old file kept
        rec.abort()
        raise
    bar = None
    if progress and sys.stderr.isatty():
        from tqdm import tqdm
        bar = tqdm(total=expected_frames(name, p), unit="frame", desc=f"sim {name}", leave=False)
    mod = SCENARIOS[name]
    trials: list[dict] = []
    interrupted = False
    signum = 0

    def frame_done(n: int) -> None:            # between frames: the log holds whole records
        if stop.signum:
            raise _Stopped(stop.signum)
        if bar is not None:
            bar.update(n)

    try:
        frame_done(0)                          # a signal while the log was being opened
        trials = mod.stage(sim, progress=frame_done, **p)
    except KeyboardInterrupt as e:             # SIGINT, or SIGTERM/SIGHUP unwound the same way
        interrupted = True
        signum = int(getattr(e, "signum", 2))
    except BaseException:                      # a failed simulation writes no log (an interrupted one does)
        rec.abort()
        raise
    finally:
        rec.close()                            # a no-op after abort
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    return ScenarioResult(name=name, seed=seed, params=p, log=str(out), trials=trials,
                          summary=mod.summarise(trials) if trials else {}, frames=sim.frame,
                          sim_seconds=sim.frame / 30.0, wall_seconds=wall, messages=rec.messages,
                          interrupted=interrupted, signum=signum, preset=preset, field=field)
