"""One replay pass of a log: the check against the logged outputs, the summary, the
annotated export fed as it goes, and (when asked for) the results and decision diffs.
Shared by ``offnao replay`` and ``offnao demo``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Optional

from offnao.inspect.summary import ReplaySummary, progress
from replay.loop.compare import CheckReport, check, decision_diffs
from replay.loop.replayer import Replayer

if TYPE_CHECKING:                   # the writer is imported only by a caller that writes (start-up)
    from replay.io.annotate import AnnotatedWriter


@dataclass
class ReplayPass:
    """One replay of a log: the check against the logged outputs, the summary, and (when
    asked for) the results kept for the renderers and the decision diffs."""

    check: CheckReport
    summary: ReplaySummary
    results: list = field(default_factory=list)
    diffs: list = field(default_factory=list)
    their_compared: int = 0      # decisions with a comparable motion command of the robot's own

def replay_pass(rp: Replayer, *, label: str, annotated: Optional[AnnotatedWriter] = None,
                keep: bool = False, diff: bool = False, against: str = "logged") -> ReplayPass:
    """Replay once, feeding the annotated export (closed at the end) as it goes."""
    summary, results, diffs = ReplaySummary(), [], []
    theirs = [0]

    def feed():
        for res in progress(rp.run(tap=annotated.group if annotated else None), rp.path, label):
            summary.add(res)
            if annotated:
                annotated.results([res])
            if keep:
                results.append(res)
            if diff:
                diffs.extend(decision_diffs([res], against))
                th = res.their_motion
                theirs[0] += res.outputs.decision is not None and th is not None and th.action is not None
            yield res

    try:
        rep = check(feed())
    except BaseException:
        if annotated:
            annotated.abort()
        raise
    return ReplayPass(rep, summary, results, diffs, theirs[0])
