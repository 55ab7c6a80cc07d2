"""Messages put back in log-time order within a window (the reader's last stage)."""

from __future__ import annotations

import heapq
from collections import deque
from typing import Iterable, Iterator, Optional

from replay.io.message import LogMessage, ReadStats


def in_log_time_order(batches: Iterable[Iterable[LogMessage]], window: int,
                      stats: ReadStats) -> Iterator[LogMessage]:
    """The messages of ``batches`` (in file order) in log-time order, as far as a window of
    ``window`` messages allows: a later straggler is yielded anyway and counted in
    ``stats.non_monotonic``. ``stats.messages`` counts every message.

    Messages wait in a buffer while they come in log-time order (the common case; the
    oldest is on the left, and it is the heap's minimum): the first one out of order turns
    the buffer into the heap."""
    buf: deque[LogMessage] = deque()
    append, popleft = buf.append, buf.popleft
    heap: Optional[list[tuple[int, int, LogMessage]]] = None
    full = False
    tail = -1
    out = None
    last = None
    n = 0
    for batch in batches:
        for lm in batch:
            stats.messages += 1
            t = lm.log_time_ns
            if heap is None:
                if t >= tail:
                    tail = t
                    append(lm)
                    if full:
                        out = popleft()
                        yield out
                    elif len(buf) > window:
                        full = True
                        out = popleft()
                        yield out
                    continue
                last = None if out is None else out.log_time_ns  # the latest yielded
                heap = [(m.log_time_ns, i, m) for i, m in enumerate(buf)]  # sorted: a heap
                n = len(heap)
                buf.clear()
            n += 1
            heapq.heappush(heap, (t, n, lm))
            if len(heap) > window:
                t, _, out = heapq.heappop(heap)
                if last is not None and t < last:
                    stats.non_monotonic += 1
                last = t if last is None else max(last, t)
                yield out
    while buf:
        yield popleft()
    while heap:
        t, _, out = heapq.heappop(heap)
        if last is not None and t < last:
            stats.non_monotonic += 1
        last = t if last is None else max(last, t)
        yield out
