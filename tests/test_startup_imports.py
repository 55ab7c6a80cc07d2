"""Start-up: a command loads only what it uses. Telling an offnao log from a ROS 2 bag must not
import rosbags, and replaying without writing must not import mcap's writer (with
importlib.metadata, ~0.05 s); together ~0.1 s of every command (docs/performance.md,
"Fifth pass"). Each check runs in a fresh interpreter, as a user's command does."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tests.minilog import write_minilog

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("rosbags", "rosbags.rosbag2", "replay.io.bag.source", "mcap.writer", "replay.io.writer")


def _loaded_after(code: str) -> list[str]:
    probe = (f"import json, sys\n{code}\n"
             f"print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))")
    p = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_the_command_line_loads_no_bag_reader_and_no_writer():
    assert _loaded_after("import offnao.cli.main") == []


def test_a_replay_that_writes_nothing_loads_neither(tmp_path):
    log = write_minilog(tmp_path / "mini.mcap", frames=30)
    code = ("import contextlib, io\nfrom offnao.cli.main import main\n"
            f"with contextlib.redirect_stdout(io.StringIO()):\n    assert main(['replay', {str(log)!r}, '--json']) == 0")
    assert _loaded_after(code) == []


def test_the_probe_sees_a_writer_when_one_is_written(tmp_path):
    """The same probe, for a replay that writes an annotated log: the writer is there (so the
    two tests above can fail)."""
    log = write_minilog(tmp_path / "mini.mcap", frames=30)
    out = tmp_path / "out.mcap"
    code = ("import contextlib, io\nfrom offnao.cli.main import main\n"
            f"with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    assert main(['replay', {str(log)!r}, '--json', '--mcap', {str(out)!r}]) == 0")
    assert _loaded_after(code) == ["mcap.writer", "replay.io.writer"]
    assert out.exists()


def test_a_bag_is_still_told_apart_from_an_offnao_log(tmp_path):
    from replay.io.formats import bag_kind
    log = write_minilog(tmp_path / "mini.mcap", frames=5)
    assert bag_kind(log) is None
    db = tmp_path / "x.db3"
    db.write_bytes(b"SQLite format 3\x00" + bytes(100))
    assert bag_kind(db) == "sqlite3"
    assert bag_kind(tmp_path / "missing") is None


def test_a_command_looks_up_offnao_s_version_only_when_asked(tmp_path):
    """``--version`` reads the installed version through importlib.metadata (~13 ms with the
    lookup); building the parser for any other command must not."""
    log = write_minilog(tmp_path / "mini.mcap", frames=30)
    probe = ("import contextlib, io, sys\nfrom offnao.cli.main import main\n"
             f"with contextlib.redirect_stdout(io.StringIO()):\n    assert main(['replay', {str(log)!r}, '--json']) == 0\n"
             "print('importlib.metadata' in sys.modules)")
    p = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0 and p.stdout.strip().splitlines()[-1] == "False", p.stdout + p.stderr
    v = subprocess.run([sys.executable, "-m", "offnao", "--version"], capture_output=True, text=True, cwd=ROOT,
                       timeout=120)
    import tomllib
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert v.returncode == 0 and v.stdout.strip() == f"offnao {version}", v.stdout + v.stderr
