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
from replay.io.formats import MCAP_MAGIC, SQLITE_MAGIC, bag_kind, head_bytes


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
    bad_stamps: int = 0                                              # receive times outside 0 .. 2^63 - 1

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
        if self.bad_stamps:
            out.append(f"{path}: {self.bad_stamps} messages with a negative receive time skipped")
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
        self._tmp = None
        self.last_read_ns = -1
        self.pass_messages = 0
        self.pass_bad = 0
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

    def _storage_files(self) -> list[Path]:
        p = Path(self.path)
        return sorted(p.glob("*.db3")) + sorted(p.glob("*.mcap")) if p.is_dir() else []

    def _open(self) -> Any:
        try:
            rd = Reader(self._target)
            rd.open()
        except Exception as e:  # noqa: BLE001 - rosbags raises ReaderError, apsw and yaml errors
            files = self._storage_files()
            if self.kind == "directory" and self._target == Path(self.path) and len(files) == 1:
                try:
                    rd = self._open_storage(files[0])
                    self.stats.fallback = (f"metadata.yaml disagrees with {files[0].name} "
                                           f"({_describe(e)}): read the storage file on its own")
                    self._target = files[0]
                    return rd
                except LogError:
                    pass
            if self._target.is_file():
                return self._open_storage(self._target, first_error=e)
            raise LogError(f"{self.path}: cannot open the bag ({_describe(e)})") from None
        if self.kind == "directory" and self._target == Path(self.path):
            return self._checked_against_storage(rd)
        self._check_sqlite_size(self._target)
        return rd

    def _open_storage(self, path: Path, first_error: Optional[BaseException] = None) -> Any:
        """A storage file on its own; a cut one recovered up to the cut."""
        try:
            rd = Reader(path)
            rd.open()
            self._check_sqlite_size(path)
            return rd
        except Exception as e:  # noqa: BLE001
            err = first_error or e
        head = head_bytes(path)
        if head.startswith(SQLITE_MAGIC):
            rd = self._recover_sqlite(path)
        elif head.startswith(MCAP_MAGIC):
            rd = _StreamedMcap(path)
            if rd.truncated:
                self.stats.truncated, self.stats.truncation = True, rd.truncation
        else:
            rd = None
        if rd is None or not rd.connections:
            raise LogError(f"{self.path}: cannot open the bag ({_describe(err)})") from None
        return rd

    def _checked_against_storage(self, rd: Reader) -> Any:
        """metadata.yaml is an index of its storage file: where the two disagree (topics,
        types or counts), the storage file is what was recorded."""
        files = self._storage_files()
        if len(files) != 1:
            return rd
        try:
            alone = Reader(files[0])
            alone.open()
        except Exception:  # noqa: BLE001 - the storage file cannot stand alone: trust the directory
            return rd
        meta = sorted((c.topic, c.msgtype, c.msgcount) for c in rd.connections)
        real = sorted((c.topic, c.msgtype, c.msgcount) for c in alone.connections)
        if meta == real:
            alone.close()
            return rd
        diff = sorted(set(meta) ^ set(real))[:2]
        self.stats.fallback = (f"metadata.yaml disagrees with {files[0].name} (e.g. "
                               + "; ".join(f"{t} {ty} x{n}" for t, ty, n in diff)
                               + "): read the storage file on its own")
        rd.close()
        self._target = files[0]
        self._check_sqlite_size(files[0])
        return alone

    def _check_sqlite_size(self, path: Path) -> None:
        """A .db3 shorter than its header's page count lost its end (rosbags may not notice)."""
        head = head_bytes(path, 100)
        if not head.startswith(SQLITE_MAGIC) or len(head) < 100:
            return
        page = int.from_bytes(head[16:18], "big")
        page = 65536 if page == 1 else page
        pages = int.from_bytes(head[28:32], "big")
        valid = head[92:96] == head[24:28]             # the header's page count is current
        size = os.path.getsize(path)
        if valid and page and pages * page > size:
            self.stats.truncated = True
            self.stats.truncation = f"the file is {size} bytes, its header says {pages * page}"

    def _recover_sqlite(self, path: Path) -> Optional[Reader]:
        """A cut .db3: its whole pages with the header's page count set to them, and from
        those every row sqlite can still read (in id order, up to the first damaged page),
        copied into a fresh database with the same tables: the recovered bag."""
        import sqlite3
        import tempfile
        head = head_bytes(path, 100)
        if len(head) < 100:
            return None
        page = int.from_bytes(head[16:18], "big")
        page = 65536 if page == 1 else page
        pages = os.path.getsize(path) // page if page else 0
        if pages < 2:
            return None
        self._tmp = tempfile.TemporaryDirectory(prefix="offnao-bag-recover-")
        cut = Path(self._tmp.name) / "whole-pages.tmp"
        with open(path, "rb") as f, open(cut, "wb") as g:
            g.write(f.read(pages * page))
        with open(cut, "r+b") as g:
            g.seek(24)
            counter = g.read(4)
            g.seek(28)
            g.write(pages.to_bytes(4, "big"))
            g.seek(92)
            g.write(counter)                           # mark the page count current
        fresh = Path(self._tmp.name) / "recovered.db3"
        kept = 0
        try:
            src = sqlite3.connect(f"file:{cut}?mode=ro", uri=True)
            dst = sqlite3.connect(fresh)
            for (sql,) in src.execute("SELECT sql FROM sqlite_master WHERE type = 'table'"):
                dst.execute(sql)
            for table in ("schema", "metadata", "topics"):
                try:
                    rows = src.execute(f"SELECT * FROM {table}").fetchall()
                except sqlite3.Error:
                    continue
                if rows:
                    marks = ",".join("?" * len(rows[0]))
                    dst.executemany(f"INSERT INTO {table} VALUES ({marks})", rows)
            cur = src.execute("SELECT id, topic_id, timestamp, data FROM messages ORDER BY id")
            try:
                for row in cur:
                    dst.execute("INSERT INTO messages VALUES (?, ?, ?, ?)", row)
                    kept += 1
            except sqlite3.Error:
                pass                                   # the first damaged page: what came before is kept
            dst.commit()
            src.close()
            dst.close()
            rd = Reader(fresh)
            rd.open()
        except Exception:  # noqa: BLE001 - nothing readable survived
            return None
        self.stats.truncated = True
        self.stats.truncation = f"the .db3 was cut: {kept} messages readable before the damage"
        return rd

    def _distro(self) -> Optional[str]:
        try:
            d = self.reader.ros_distro
            if d:
                return d
        except Exception:  # noqa: BLE001
            pass
        if str(self._target).endswith(".db3"):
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
        n = 0
        self.pass_bad = 0
        try:
            for c, t, data in self.reader.messages(conns):
                n += 1
                t = int(t)
                if t < 0:            # sqlite's INTEGER is signed: a corrupt stamp (MCAP's are unsigned)
                    self.stats.bad_stamps = max(self.stats.bad_stamps, self.pass_bad + 1)
                    self.pass_bad += 1
                    continue
                self.last_read_ns = max(self.last_read_ns, t)
                yield c.topic, c.msgtype, t, data
        except Exception as e:  # noqa: BLE001 - a cut or corrupt storage file: keep what was read
            self.stats.truncated = True
            self.stats.truncation = self.stats.truncation or _describe(e)
        finally:                                          # per pass: the most any pass has read
            self.stats.messages = max(self.stats.messages, n)
            self.pass_messages = n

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
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self) -> "BagSource":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class _StreamedMcap:
    """A rosbag2 MCAP that rosbags cannot open (a cut file: no footer), read with offnao's
    streaming MCAP reader up to the cut. The same interface as rosbags' Reader."""

    def __init__(self, path: Path) -> None:
        from rosbags.interfaces import Connection, MessageDefinition, MessageDefinitionFormat

        from replay.io.reader import LogReader
        self.path = path
        seen: dict[str, list] = {}
        rd = LogReader(path)
        for m in rd:
            if m.status == "unknown" and m.schema_name:
                s = seen.setdefault(m.topic, [m.schema_name, 0, m.log_time_ns, m.log_time_ns,
                                              m.schema_data.decode("utf-8", "replace")])
                s[1] += 1
                s[3] = m.log_time_ns
        self.truncated, self.truncation = rd.stats.truncated, rd.stats.truncation
        self.connections = [Connection(i + 1, t, s[0], MessageDefinition(MessageDefinitionFormat.MSG, s[4]), "", s[1],
                                       None, self) for i, (t, s) in enumerate(sorted(seen.items()))]
        self.start_time = min((s[2] for s in seen.values()), default=0)
        self.end_time = max((s[3] for s in seen.values()), default=-1) + 1
        self.ros_distro = None

    def messages(self, connections, start=None, stop=None):
        from replay.io.reader import LogReader
        by_topic = {c.topic: c for c in connections}
        for m in LogReader(self.path, topics=list(by_topic)):
            if m.status == "unknown" and m.topic in by_topic:
                yield by_topic[m.topic], m.log_time_ns, m.data

    def close(self) -> None:
        pass


def duration_s(stats: list[TopicStat]) -> float:
    firsts = [s.first_ns for s in stats if s.first_ns is not None]
    lasts = [s.last_ns for s in stats if s.last_ns is not None]
    return (max(lasts) - min(firsts)) * 1e-9 if firsts and lasts else 0.0


def finite(*vals: float) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals)
