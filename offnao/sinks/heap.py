"""The cyclic garbage collector kept off the replay results while a sink renders them (ours).

The Rerun file sink walks results that are already in memory (``offnao replay --rrd`` keeps
them for the check pass, the bench holds a whole match) and allocates many short-lived objects
as it goes (a dozen lists and tuples per result). Those allocations trigger full collections, and each full collection scans every
tracked object, the results included: for a 10-minute 5-robot match (90,455 results) that
was 2.2 of 9.9 s of ``write_rrd`` (docs/performance.md, "Third pass"). The video sink allocates
far less per frame: there it made no difference that the machine's noise did not hide, so it
is not used there. ``frozen_heap()``
moves the objects alive at entry into the permanent generation (``gc.freeze``) and gives
them back at exit; reference counting still frees everything as usual, and a cycle made
of objects that were alive at entry is collected after the exit instead of during it.
"""

from __future__ import annotations

import contextlib
import gc
from typing import Iterator

_depth = [0]


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """Re-entrant: only the outermost exit unfreezes."""
    _depth[0] += 1
    if _depth[0] == 1:
        gc.freeze()
    try:
        yield
    finally:
        _depth[0] -= 1
        if _depth[0] == 0:
            gc.unfreeze()
