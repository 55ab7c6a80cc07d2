"""What kind of file a log is, without loading what reads it: the MCAP and SQLite magics,
the path type, and ``bag_kind`` (a ROS 2 bag or not). Kept apart from the readers so that
telling an offnao log from a bag does not import rosbags (~0.06 s of every command's start)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional, Union

PathLike = Union[str, os.PathLike]

SQLITE_MAGIC = b"SQLite format 3\x00"
MCAP_MAGIC = b"\x89MCAP0\r\n"


def head_bytes(path: Path, n: int = 16) -> bytes:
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


def bag_kind(path: PathLike) -> Optional[str]:
    """'directory', 'sqlite3' or 'mcap' for a ROS 2 bag; None for anything else (an offnao
    log, another MCAP, a file that is neither)."""
    p = Path(path)
    if p.is_dir():
        if (p / "metadata.yaml").exists() or any(p.glob("*.db3")) or any(p.glob("*.mcap")):
            return "directory"
        return None
    head = head_bytes(p)
    if head.startswith(SQLITE_MAGIC):
        return "sqlite3"
    if head.startswith(MCAP_MAGIC) and _mcap_is_ros2(p):
        return "mcap"
    return None
