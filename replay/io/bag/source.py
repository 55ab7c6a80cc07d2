"""Opening ROS 2 bags (rosbag2): a bag directory (metadata.yaml plus .db3 or .mcap files),
a bare ``.db3`` (Humble: sqlite3 schema 3, no metadata.yaml, no definitions inside) or a
rosbag2 ``.mcap``. Reading is ``rosbags``'; this module only decides what a path is, turns
the library's failures into one line naming the file (``LogError``, exit 2) or a counted
warning, and decodes CDR with the type store of ``types.py``.

Recovery, in the spirit of replay.io.reader: a bag whose messages stop early (a truncated or
corrupt .db3) yields what came before, with one warning; a metadata.yaml that disagrees with
its storage file is set aside and the storage file read on its own, with one warning; a
message that fails to decode, or whose type has no definition, is counted and skipped.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Optional

from rosbags.rosbag2 import Reader

from replay.core.errors import LogError
from replay.io.bag.types import typestore_for

SQLITE_MAGIC = b"SQLite format 3\x00"
MCAP_MAGIC = b"\x89MCAP0\r\n"


def _head(path: Path, n: int = 16) -> bytes:
    try:
        with open(path, "rb") as f:
            return f.read(n)
    except OSError:
        return b""


def _mcap_is_ros2(path: Path) -> bool:
    """A rosbag2 MCAP: header profile "ros2", or CDR messages / ros2msg schemas."""
    from mcap.stream_reader import StreamReader
    try:
        with open(path, "rb") as f:
            for rec in StreamReader(f, skip_magic=False).records:
                name = type(rec).__name__
                if name == "Header":
                    if rec.profile == "ros2":
                        return True
                elif name == "Schema":
                    if rec.encoding in ("ros2msg", "ros2idl"):
                        return True
                elif name == "Channel":
                    return rec.message_encoding == "cdr"
                elif name in ("Message", "Chunk", "Footer"):
                    return False
    except Exception:  # noqa: BLE001 - not readable as MCAP: the offnao reader says why
        return False
    return False


def bag_kind(path: str | os.PathLike) -> Optional[str]:
    """'directory', 'sqlite3' or 'mcap' for a ROS 2 bag; None for anything else (an offnao
    log, another MCAP, a file that is neither)."""
    p = Path(path)
    if p.is_dir():
        if (p / "metadata.yaml").exists() or any(p.glob("*.db3")) or any(p.glob("*.mcap")):
            return "directory"
        return None
    head = _head(p)
    if head.startswith(SQLITE_MAGIC):
        return "sqlite3"
    if head.startswith(MCAP_MAGIC) and _mcap_is_ros2(p):
        return "mcap"
    return None


@dataclass
class TopicStat:
    topic: str
    msgtype: str
    count: int
    first_ns: Optional[int] = None
    last_ns: Optional[int] = None

    @property
    def rate_hz(self) -> Optional[float]:
        if self.count > 1 and self.first_ns is not None and self.last_ns is not None and self.last_ns > self.first_ns:
            return (self.count - 1) / ((self.last_ns - self.first_ns) * 1e-9)
        return None


@dataclass
class BagStats:
    """What a read found, filled in as it goes (like replay.io.reader.ReadStats)."""

    messages: int = 0
    decode_failures: dict[str, int] = field(default_factory=dict)    # topic -> count
    undefined: dict[str, str] = field(default_factory=dict)          # topic -> type without a definition
    truncated: bool = False
    truncation: str = ""
    fallback: str = ""                                               # why metadata.yaml was set aside

    def warnings(self, path: str) -> list[str]:
        out = []
        if self.fallback:
            out.append(f"{path}: {self.fallback}")
        if self.truncated:
            out.append(f"{path}: bag ends early ({self.truncation}); recovered {self.messages} messages before it")
        for topic, msgtype in sorted(self.undefined.items()):
            out.append(f"{path}: {topic} not decoded: no definition of {msgtype}")
        if self.decode_failures:
            total = sum(self.decode_failures.values())
            where = ", ".join(f"{t} {n}" for t, n in sorted(self.decode_failures.items())[:5])
            out.append(f"{path}: {total} messages failed to decode and were skipped ({where})")
        return out


def _describe(e: BaseException) -> str:
    text = str(e).strip().splitlines()[0] if str(e).strip() else ""
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


class BagSource:
    """One robot's bag, opened. ``topics`` maps topic -> type; ``stats`` fills as you read."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = str(path)
        self.kind = bag_kind(path)
        if self.kind is None:
            raise LogError(f"{self.path}: not a ROS 2 bag (a directory with metadata.yaml, a .db3 or a rosbag2 .mcap)")
        self.stats = BagStats()
        self._target = self._storage_path()
        self.reader = self._open()
        conns = self.reader.connections
        self.connections = conns
        self.topics: dict[str, str] = {}
        for c in conns:
            self.topics.setdefault(c.topic, c.msgtype)
        self.typestore = typestore_for(conns)
        for c in conns:
            if c.msgtype not in self.typestore.types:
                self.stats.undefined[c.topic] = c.msgtype
        self.distro = self._distro()

    # -- opening ----------------------------------------------------------------------
    def _storage_path(self) -> Path:
        """What rosbags opens: the path itself, or for a directory without metadata.yaml
        its one storage file."""
        p = Path(self.path)
        if self.kind == "directory" and not (p / "metadata.yaml").exists():
            files = sorted(p.glob("*.db3")) + sorted(p.glob("*.mcap"))
            if len(files) != 1:
                raise LogError(f"{self.path}: no metadata.yaml and {len(files)} storage files: cannot tell which to read")
            self.stats.fallback = f"no metadata.yaml: read {files[0].name} on its own"
            return files[0]
        return p

    def _open(self) -> Reader:
        try:
            rd = Reader(self._target)
            rd.open()
            return rd
        except Exception as e:  # noqa: BLE001 - rosbags raises ReaderError, apsw and yaml errors
            if self.kind == "directory" and self._target == Path(self.path):
                files = sorted(Path(self.path).glob("*.db3")) + sorted(Path(self.path).glob("*.mcap"))
                if len(files) == 1:
                    try:
                        rd = Reader(files[0])
                        rd.open()
                        self.stats.fallback = (f"metadata.yaml disagrees with {files[0].name} "
                                               f"({_describe(e)}): read the storage file on its own")
                        self._target = files[0]
                        return rd
                    except Exception:  # noqa: BLE001 - the storage file is no better
                        pass
            raise LogError(f"{self.path}: cannot open the bag ({_describe(e)})") from None

    def _distro(self) -> Optional[str]:
        try:
            d = self.reader.ros_distro
            if d:
                return d
        except Exception:  # noqa: BLE001
            pass
        if self.kind == "sqlite3" or str(self._target).endswith(".db3"):
            import sqlite3
            try:
                with sqlite3.connect(f"file:{self._target}?mode=ro", uri=True) as c:
                    row = c.execute("SELECT ros_distro FROM schema").fetchone()
                    return row[0] if row else None
            except sqlite3.Error:
                return None
        return None

    # -- reading ----------------------------------------------------------------------
    def messages(self, topics: Optional[Iterable[str]] = None) -> Iterator[tuple[str, str, int, bytes]]:
        """(topic, type, receive time ns, CDR bytes) in receive-time order."""
        want = set(topics) if topics is not None else None
        conns = [c for c in self.connections if want is None or c.topic in want]
        if not conns:
            return
        try:
            for c, t, data in self.reader.messages(conns):
                self.stats.messages += 1
                yield c.topic, c.msgtype, int(t), data
        except Exception as e:  # noqa: BLE001 - a cut or corrupt storage file: keep what was read
            self.stats.truncated = True
            self.stats.truncation = _describe(e)

    def decode(self, topic: str, msgtype: str, data: bytes) -> Optional[Any]:
        """The message, or None (counted) when it does not decode."""
        if topic in self.stats.undefined:
            return None
        try:
            return self.typestore.deserialize_cdr(data, msgtype)
        except Exception:  # noqa: BLE001 - a message that fails CDR decoding is skipped
            self.stats.decode_failures[topic] = self.stats.decode_failures.get(topic, 0) + 1
            return None

    def topic_stats(self) -> list[TopicStat]:
        """Per topic: type, count and (from a time-only pass) first and last receive times."""
        stats = {c.topic: TopicStat(c.topic, c.msgtype, 0) for c in self.connections}
        for c in self.connections:
            stats[c.topic].count += getattr(c, "msgcount", 0) or 0
        counted = {t: 0 for t in stats}
        for topic, _, t, _ in self.messages():
            s = stats[topic]
            s.first_ns = t if s.first_ns is None else s.first_ns
            s.last_ns = t
            counted[topic] += 1
        for topic, n in counted.items():    # trust what was read over the index's claim
            if n or stats[topic].count:
                stats[topic].count = n
        return sorted(stats.values(), key=lambda s: s.topic)

    def close(self) -> None:
        try:
            self.reader.close()
        except Exception:  # noqa: BLE001
            pass

    def __enter__(self) -> "BagSource":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def duration_s(stats: list[TopicStat]) -> float:
    firsts = [s.first_ns for s in stats if s.first_ns is not None]
    lasts = [s.last_ns for s in stats if s.last_ns is not None]
    return (max(lasts) - min(firsts)) * 1e-9 if firsts and lasts else 0.0


def finite(*vals: float) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals)
