"""The MCAP conformance suite (every valid layout): our reader and `offnao info` read each
file and find exactly the messages listed in the `.json` beside it. The reader is run on
both of its paths: mcap's (``fast=False``) and the lean one, which must take every chunk
of the chunked files itself.

The files are a peer's test data, read in place from ../shared/mcap-conformance."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from offnao.cli.main import main
from replay.io.reader import LogReader

from conftest import SHARED, need_shared

CONFORMANCE = SHARED / "mcap-conformance" if SHARED is not None else None
FILES = sorted(CONFORMANCE.glob("*/*.mcap")) if CONFORMANCE is not None and CONFORMANCE.is_dir() else []


def test_the_conformance_suite_is_there():
    """One visible skip (or a CI failure) when the suite is missing, instead of 839 silent ones."""
    need_shared("mcap-conformance")
    assert len(FILES) == 416


IDS = [p.stem for p in FILES]


def expected(path: Path) -> dict:
    """The messages (topic, log_time, data) and other counts the .json lists."""
    records = json.loads(path.with_suffix(".json").read_text())["records"]
    channels: dict[str, str] = {}
    messages = []
    counts = {"Metadata": 0, "Attachment": 0}
    schema_names = set()
    for rec in records:
        fields = dict(rec["fields"])
        if rec["type"] == "Channel":
            channels.setdefault(fields["id"], fields["topic"])
        elif rec["type"] == "Schema":
            schema_names.add(fields["name"])
        elif rec["type"] == "Message":
            messages.append((channels[fields["channel_id"]], int(fields["log_time"]),
                             bytes(int(b) for b in fields["data"])))
        elif rec["type"] in counts:
            counts[rec["type"]] += 1
    return {"messages": messages, "schemas": schema_names, **counts}


def test_the_whole_suite_is_there():
    assert len(FILES) == 416
    assert all(p.with_suffix(".json").is_file() for p in FILES)
    assert sum(len(expected(p)["messages"]) for p in FILES) == 1768


def chunked(path: Path) -> bool:
    """The suite names its variants by feature: ``ch`` is a chunked file."""
    return "ch" in path.stem.split("-")[1:]


def test_the_suite_has_both_layouts():
    assert sum(map(chunked, FILES)) == 308 and len(FILES) - sum(map(chunked, FILES)) == 108


@pytest.mark.parametrize("fast", [False, True], ids=["mcap", "fast"])
@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_reader_yields_exactly_the_listed_messages(path, fast):
    exp = expected(path)
    reader = LogReader(path, fast=fast)
    msgs = list(reader)
    # the reader yields log-time order; equal times keep file order (a stable sort)
    want = sorted(exp["messages"], key=lambda m: m[1])
    assert [(m.topic, m.log_time_ns, m.data) for m in msgs] == want
    st = reader.stats
    assert st.messages == len(want)
    assert not st.truncated and st.invalid == 0
    # none of these are offnao messages: all kept as unknown, none fatal
    assert all(m.status == "unknown" and m.record is None for m in msgs)
    assert sum(st.unknown_topics.values()) == len(want)
    assert st.attachments == exp["Attachment"]
    assert len(st.metadata) == exp["Metadata"]
    assert set(st.schemas) == exp["schemas"]
    if fast:  # the lean walk took every chunk (there is a chunk when there is a message)
        assert reader.chunks["mcap"] == reader.chunks["skipped"] == 0
        assert (reader.chunks["fast"] > 0) == (chunked(path) and bool(want))
    else:
        assert reader.chunks == {"fast": 0, "mcap": 0, "skipped": 0}


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_info_json_in_process(path, capsys):
    n = len(expected(path)["messages"])
    assert main(["info", str(path), "--json"]) == 0
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "error" not in err
    assert out.count("\n") == 1
    d = json.loads(out)
    assert d["messages"] == n
    assert sum(t["messages"] for t in d["topics"]) == n
    assert d["truncated"] is False and d["invalid_messages"] == 0
    assert d["offnao_log"] is False and d["format_version"] is None
    assert main(["info", str(path)]) == 0
    text, err = capsys.readouterr()
    assert f"messages:    {n}\n" in text and "Traceback" not in err


# one file per kind, through the installed console script
HANDFUL = [next(p for p in FILES if p.parent.name == d)
           for d in sorted({p.parent.name for p in FILES})]


@pytest.mark.parametrize("path", HANDFUL, ids=[p.stem for p in HANDFUL])
def test_info_json_subprocess(path):
    n = len(expected(path)["messages"])
    exe = Path(sys.executable).with_name("offnao")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "offnao"]
    out = subprocess.run(cmd + ["info", str(path), "--json"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert "Traceback" not in out.stderr
    assert json.loads(out.stdout)["messages"] == n
