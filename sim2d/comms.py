"""Team communication: broadcasts with latency and loss.

Each robot broadcasts its pipeline's ``Outputs.packet`` every ``FPS / rate_hz`` frames (frame
phase = player number, so robots do not all send on the same frame). Each teammate receives
it independently: lost with probability ``loss``, otherwise after a latency drawn from
N(mean, sigma) clipped below at ``latency_min_s``. A receiver collects, at each of its ticks,
every packet that arrived since its previous tick; the simulator logs them on
``/robot/N/team/rx`` at that tick's log time (replay rule 3).
"""

from __future__ import annotations

import heapq

import numpy as np

from replay.core import records as r
from sim2d.config import FPS, CommsConfig


class Network:
    def __init__(self, cfg: CommsConfig) -> None:
        self.cfg = cfg
        self.period_frames = max(1, round(FPS / cfg.rate_hz))
        self._queues: dict[int, list[tuple[float, int, r.TeamPacket]]] = {}
        self._seq = 0
        self.sent = 0
        self.lost = 0

    def due(self, player: int, frame: int) -> bool:
        return frame % self.period_frames == player % self.period_frames

    def send(self, rng: np.random.Generator, packet: r.TeamPacket, t_send: float,
             receivers: list[int]) -> None:
        c = self.cfg
        for rx in receivers:
            u, n = float(rng.random()), float(rng.standard_normal())
            self.sent += 1
            if u < c.loss:
                self.lost += 1
                continue
            latency = max(c.latency_min_s, c.latency_mean_s + c.latency_sigma_s * n)
            self._seq += 1
            heapq.heappush(self._queues.setdefault(rx, []), (t_send + latency, self._seq, packet))

    def collect(self, receiver: int, t: float) -> list[r.TeamPacket]:
        q = self._queues.get(receiver)
        out = []
        while q and q[0][0] <= t + 1e-9:
            out.append(heapq.heappop(q)[2])
        return out

    def clear(self) -> None:
        self._queues.clear()
