"""A ``LogWriter`` in a second process, for a producer with a core to spare (ours).

The simulator spends about a third of its time in mcap's writer, which is pure Python per
message (docs/performance.md, "Tenth pass"). ``BackgroundLogWriter`` takes ``LogWriter``'s
``write_raw``, ``close`` and ``abort`` and hands the messages, in batches, through a pipe to
a child process that runs the ``LogWriter``: simulating and writing overlap on two cores. The
child makes the same calls in the same order, so the log is byte for byte the one the
``LogWriter`` writes in-process (tests/test_background_writer.py), atomically as ever: the
child writes the temporary file and renames it when ``close`` asks.

Both directions carry MessagePack (msgspec), never pickle:

* parent to child: ``["m", [[key, topic, schema_name, schema_data, schema_encoding,
  message_encoding], ...new channels], [[key, log_time_ns, data], ...]]``, then ``["close"]``
  or ``["abort"]``;
* child to parent: ``["ready"]`` once the file is open, ``["done"]`` after ``close`` or
  ``abort``, or ``["error", errno, text, filename]`` the moment anything fails (the child then
  throws its partial file away and exits). The parent raises that as the ``OSError`` the
  in-process writer would have raised, at the construction for a file that cannot be opened
  and otherwise at the next batch or at ``close``.

A full pipe blocks the sender, so a writer that falls behind holds the producer back instead
of filling memory. The child ignores SIGINT, SIGTERM and SIGHUP (a Ctrl-C reaches the whole
process group; the producer decides what to do, and closes or aborts), and a producer that
dies or exits without either (its end of the pipe closes; at exit an ``atexit`` hook closes
it before multiprocessing joins its children) makes the child abort.
"""

from __future__ import annotations

import atexit
import contextlib
import multiprocessing
import os
import signal
import sys
from typing import Any, Optional

import msgspec

from replay.io.formats import PathLike

BATCH_MESSAGES = 512   # (ours) ~60-120 kB of JSON a batch: one pipe write per ~10 frames of a 5-robot match
_ENC = msgspec.msgpack.Encoder()
_DEC = msgspec.msgpack.Decoder()
_SIGNALS = tuple(s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM", "SIGHUP")) if s is not None)


def can_fork() -> bool:
    """Whether this platform starts a child by fork (POSIX): the child then needs no imports."""
    return "fork" in multiprocessing.get_all_start_methods()


class BackgroundUnavailable(OSError):
    """No writer process could be started (fork failed): write in-process instead."""


def _error(e: BaseException) -> bytes:
    if isinstance(e, OSError):
        return _ENC.encode(["error", "os", e.errno, e.strerror or str(e),
                            e.filename if isinstance(e.filename, str) else None])
    return _ENC.encode(["error", "other", None, f"{type(e).__name__}: {e}", None])


def _abort(writer) -> None:
    """Throw the partial log away; a second failure there (a full disk fails the flush of the
    close too) is not the one to report, and the temporary file is gone all the same
    (``LogWriter`` unlinks it in a ``finally``)."""
    try:
        writer.abort()
    except BaseException:              # noqa: BLE001, S110
        pass


def _serve(path: str, metadata: Optional[dict[str, str]], commands, replies, theirs) -> None:
    """The child: a LogWriter fed from ``commands`` until close, abort or the producer's end."""
    for s in _SIGNALS:
        signal.signal(s, signal.SIG_IGN)
    theirs.close()                     # the producer's end, inherited: EOF must mean the producer is gone
    from replay.io.writer import LogWriter
    try:
        writer = LogWriter(path, metadata=metadata)
    except BaseException as e:         # noqa: BLE001 - every failure goes back as one line
        replies.send_bytes(_error(e))
        return
    replies.send_bytes(_ENC.encode(["ready", writer.temporary_path]))
    channels: dict[int, tuple] = {}
    try:
        while True:
            cmd = _DEC.decode(commands.recv_bytes())
            if cmd[0] == "m":
                for key, *channel in cmd[1]:
                    channels[key] = tuple(channel)
                for key, t_ns, data in cmd[2]:
                    topic, name, schema, schema_encoding, message_encoding = channels[key]
                    writer.write_raw(topic, name, schema, data, t_ns, schema_encoding, message_encoding)
            else:
                writer.close() if cmd[0] == "close" else writer.abort()
                replies.send_bytes(_ENC.encode(["done"]))
                return
    except EOFError:                   # the producer went away without closing: no log
        _abort(writer)
    except BaseException as e:         # noqa: BLE001
        _abort(writer)
        replies.send_bytes(_error(e))


class BackgroundLogWriter:
    """``LogWriter(path, metadata=...)`` run by a child process (Linux: started by fork).

    ``write_raw`` checks its arguments as it is called (the child would find a wrong type only
    later, and the error would then look like a failure of the file) and copies a data buffer
    that is not ``bytes`` (the caller may change it before the batch is sent)."""

    def __init__(self, path: PathLike, *, metadata: Optional[dict[str, str]] = None) -> None:
        ctx = multiprocessing.get_context("fork")
        cmd_read, self._commands = ctx.Pipe(duplex=False)
        self._replies, reply_write = ctx.Pipe(duplex=False)
        self.path = str(path)
        self._tmp: Optional[str] = None
        self._proc = ctx.Process(target=_serve, args=(self.path, metadata, cmd_read, reply_write, self._commands),
                                 name="offnao-log-writer", daemon=True)
        try:
            self._proc.start()
        except OSError as e:           # e.g. EAGAIN: no process to be had
            for c in (cmd_read, reply_write, self._commands, self._replies):
                c.close()
            raise BackgroundUnavailable(e.errno, f"no log writer process: {e.strerror or e}") from None
        cmd_read.close()               # the child's ends: held only by the child from now on
        reply_write.close()
        self._keys: dict[tuple, int] = {}
        self._new: list[list[Any]] = []
        self._batch: list[list[Any]] = []
        self._closed = False
        atexit.register(self._finish)  # an exit without close or abort: the child sees EOF and aborts
        self._tmp = self._reply("ready")[1]  # raises the child's OSError for a file it cannot open

    def write_raw(self, topic: str, schema_name: str, schema_data: bytes, data: bytes, log_time_ns: int,
                  schema_encoding: str = "jsonschema", message_encoding: str = "json") -> None:
        if self._closed:
            raise ValueError(f"{self.path}: the log is closed")
        channel = (topic, schema_name, schema_data, schema_encoding, message_encoding)
        key = self._keys.get(channel)
        if key is None:
            if not (all(type(x) is str for x in (topic, schema_name, schema_encoding, message_encoding))
                    and type(schema_data) is bytes):
                raise TypeError(f"write_raw takes str topic, schema name and encodings and bytes schema data, "
                                f"not {', '.join(type(x).__name__ for x in channel)}")
            key = self._keys[channel] = len(self._keys)
            self._new.append([key, *channel])
        if data.__class__ is not bytes:
            data = memoryview(data).tobytes()      # a TypeError for what is not a buffer
        t = int(log_time_ns)
        if not 0 <= t < 1 << 64:
            raise ValueError(f"log time {t} ns is outside an MCAP log time (0 to 2**64 - 1)")
        self._batch.append([key, t, data])
        if len(self._batch) >= BATCH_MESSAGES:
            self._flush()

    def _flush(self) -> None:
        if self._replies.poll():       # the child failed at the last batch
            self._reply("done")
        payload = _ENC.encode(["m", self._new, self._batch])
        self._new, self._batch = [], []
        self._send(payload)

    def _send(self, payload: bytes) -> None:
        try:
            self._commands.send_bytes(payload)
        except (BrokenPipeError, ConnectionResetError):
            self._reply("done")        # the child's own reason, if it sent one
            raise

    def _reply(self, expected: str) -> list:
        """The child's next reply; its error (or its death) raised as the in-process writer's
        would be: an OSError for the file, anything else a RuntimeError."""
        try:
            msg = _DEC.decode(self._replies.recv_bytes())
        except (EOFError, OSError):
            self._finish(failed=True)
            raise OSError(f"{self.path}: the log writer process stopped (exit code {self._proc.exitcode})") from None
        if msg[0] == "error":
            self._finish(failed=True)
            _, kind, errno, text, filename = msg
            if kind != "os":
                raise RuntimeError(f"the log writer process failed: {text}")
            raise OSError(errno, text, filename) if errno is not None else OSError(f"{self.path}: {text}")
        if msg[0] != expected:
            self._finish(failed=True)
            raise OSError(f"{self.path}: the log writer process replied {msg[0]!r}, not {expected!r}")
        return msg

    def _finish(self, failed: bool = False) -> None:
        """Done with the child. ``failed``: it may have died before throwing its temporary
        file away (killed: the OOM killer, a ``kill -9``), so that is done here."""
        self._closed = True
        atexit.unregister(self._finish)
        self._commands.close()
        self._proc.join()
        self._replies.close()
        if failed and self._tmp:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self._tmp)

    def close(self) -> None:
        """Write what is left, finish the log and wait until it is in place."""
        if self._closed:
            return
        if self._batch or self._new:
            self._flush()
        self._send(_ENC.encode(["close"]))
        self._reply("done")
        self._finish()

    def abort(self) -> None:
        """Throw the partial log away (the file at the path stays as it was) and wait for that."""
        if self._closed:
            return
        try:
            self._commands.send_bytes(_ENC.encode(["abort"]))
            self._reply("done")
        except OSError:                # the child is gone already (its file removed by _finish)
            pass
        if not self._closed:
            self._finish()


def background_possible() -> bool:
    """Whether a second process helps: Linux (fork is safe there; on macOS system libraries may
    not survive it), and this process may use two cores."""
    if not sys.platform.startswith("linux") or not can_fork():
        return False
    return len(os.sched_getaffinity(0)) >= 2 and not multiprocessing.current_process().daemon
