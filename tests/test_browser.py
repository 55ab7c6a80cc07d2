"""End to end in a real browser: `offnao replay LOG --serve` opened in headless Chromium.

The test simulates a short penalty, serves its replay with `offnao replay LOG --serve
--port P` (a subprocess, as a user would run it), opens the printed URL in Debian's
chromium driven by Playwright, waits until the recording is drawn, saves a screenshot
and checks that the field view shows the field's colours from offnao/sinks/shapes.py, that
it starts at our goal's end (a penalty), and that the page logged no decoding errors or
uncaught exceptions. The same run writes an .rrd (--rrd), from which the layout is checked:
the field view's bounds, the legends hidden, large uncertainty drawn faint.
docs/browser-test.md says what is checked, what console noise is ignored and why, and how
the test skips.

Needs chromium (/usr/bin/chromium or `chromium` on PATH) and the `playwright` package;
without them it skips (with a warning, so `pytest -q` shows why), unless the environment
variable CI is set: in CI a missing browser is a failure.
OFFNAO_BROWSER_SCREENSHOT=PATH also copies the final screenshot there (docs/screenshot.png
is made that way).
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from offnao.sinks import shapes as draw
from replay.core.field import SPL2011

import synthetic

pytestmark = pytest.mark.browser

VIEWPORT = {"width": 1400, "height": 900}
LOAD_TIMEOUT_S = 90.0     # the software rasteriser (SwiftShader) is slow; seen: 10-20 s
URL_TIMEOUT_S = 60.0      # `offnao replay --serve` prints the URL after replaying the log
POLL_S = 2.0
CHROMIUM_ARGS = [         # /work/.library/env/machines/python.md: known to work here
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]
URL_LINE = re.compile(r"serving the Rerun web viewer at (http://\S+)")


# ---------------------------------------------------------------- prerequisites


def _chromium() -> str | None:
    if os.access("/usr/bin/chromium", os.X_OK):
        return "/usr/bin/chromium"
    return shutil.which("chromium")


def _require(ok: bool, reason: str) -> None:
    """Skip with the reason shown, or, under CI, fail: there the test must run."""
    if ok:
        return
    if os.environ.get("CI"):
        pytest.fail(f"browser test cannot run in CI: {reason}", pytrace=False)
    warnings.warn(f"browser test skipped: {reason}", pytest.PytestWarning, stacklevel=2)
    pytest.skip(reason)


def _prerequisites() -> str:
    exe = _chromium()
    _require(exe is not None, "no chromium (/usr/bin/chromium or `chromium` on PATH); "
             "`make test` installs it with apt-get where it can, or `apt-get install chromium`")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError as e:
        _require(False, f"the playwright package is not importable ({e}); "
                 "`pip install -e '.[test]'` (do not run `playwright install`: it downloads)")
    return exe  # type: ignore[return-value]


# ---------------------------------------------------------------- helpers


def _offnao(*args: str) -> list[str]:
    return [sys.executable, "-m", "offnao", *args]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


class Server:
    """`offnao replay LOG --serve --port P` in its own process group."""

    def __init__(self, log: Path, port: int, stderr_path: Path, *extra: str):
        self.port = port
        self.lines: list[str] = []
        self.url: str | None = None
        self._found = threading.Event()
        self._err = open(stderr_path, "w")
        self.proc = subprocess.Popen(
            _offnao("replay", str(log), "--serve", "--port", str(port), *extra),
            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=self._err, text=True,
            start_new_session=True)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))
            m = URL_LINE.search(line)
            if m and self.url is None:
                self.url = m.group(1)
                self._found.set()
        self._found.set()  # EOF: the process ended

    def wait_url(self, timeout: float) -> str:
        self._found.wait(timeout)
        if self.url is None:
            self.stop()
            err = Path(self._err.name).read_text()[-2000:]
            pytest.fail(f"no URL line from offnao replay --serve within {timeout:.0f} s "
                        f"(exit {self.proc.poll()}); stdout {self.lines!r}; stderr {err!r}")
        return self.url

    def stop(self) -> None:
        """SIGTERM the process group (offnao stops its rerun server on SIGTERM), then
        SIGKILL whatever is left."""
        try:
            for sig, wait in ((signal.SIGTERM, 15), (signal.SIGKILL, 5)):
                if self.proc.poll() is not None:
                    break
                try:
                    os.killpg(self.proc.pid, sig)
                except ProcessLookupError:
                    break
                try:
                    self.proc.wait(timeout=wait)
                except subprocess.TimeoutExpired:
                    continue
        finally:
            self._err.close()


# ---------------------------------------------------------------- pixels


# colours only the replayed (temporal) data draws in the field view, each also dimmed
# (the unchosen mode); the static field is FIELD_GREEN, LINE_WHITE and GOAL_YELLOW
DATA_COLOURS = (draw.robot_colour(1), draw.MOVING, draw.STATIONARY, draw.TEAM, draw.VISION,
                draw.INTERCEPT, draw.SQUAT, draw.DIVE)


def _near(img: np.ndarray, rgb, tol: int = 10) -> np.ndarray:
    return np.abs(img - np.asarray(rgb, np.int16)).max(axis=2) <= tol


def analyse(png: bytes) -> dict:
    """Pixel counts of the field's colours in a page screenshot. The field view is found
    as the bounding box of the rows and columns that are mostly FIELD_GREEN (the view's
    background from the blueprint); the counts of the other colours are inside it."""
    import cv2
    bgr = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    img = bgr[:, :, ::-1].astype(np.int16)
    h, w, _ = img.shape
    green = _near(img, draw.FIELD_GREEN, 6)
    out = {"size": (w, h), "green_px": int(green.sum()), "page_std": float(img.std())}
    rows = np.nonzero(green.sum(axis=1) > 0.3 * green.sum(axis=1).max(initial=0))[0] if green.any() else []
    cols = np.nonzero(green.sum(axis=0) > 0.3 * green.sum(axis=0).max(initial=0))[0] if green.any() else []
    if len(rows) == 0 or len(cols) == 0:
        out.update(field_box=None, field_px=0, field_std=0.0, field_colours=0, white_px=0,
                   yellow_px=0, robot_px=0, data_px=0, yellow_x=(0.0, 0.0), yellow_h=0.0)
        return out
    y0, y1, x0, x1 = int(rows.min()), int(rows.max()) + 1, int(cols.min()), int(cols.max()) + 1
    f = img[y0:y1, x0:x1]
    quant = (f // 16).reshape(-1, 3)
    data = sum(int(_near(f, c, 12).sum()) for base in DATA_COLOURS for c in (base, draw.dim(base)))
    yy, yx = np.nonzero(_near(f, draw.GOAL_YELLOW, 12))
    out.update(
        field_box=(x0, y0, x1, y1),
        field_px=int((y1 - y0) * (x1 - x0)),
        field_green_frac=float(_near(f, draw.FIELD_GREEN, 6).mean()),
        field_std=float(f.std()),
        field_colours=int(len(np.unique(quant, axis=0))),
        white_px=int(_near(f, draw.LINE_WHITE, 12).sum()),
        yellow_px=int(_near(f, draw.GOAL_YELLOW, 12).sum()),
        robot_px=int(_near(f, draw.robot_colour(1), 12).sum()),
        data_px=data,
        # where the goals are, as fractions of the view's width and height
        yellow_x=(float(yx.min() / f.shape[1]), float(yx.max() / f.shape[1])) if len(yx) else (0.0, 0.0),
        yellow_h=float((yy.max() - yy.min()) / f.shape[0]) if len(yy) else 0.0,
    )
    return out


def at_our_goal(a: dict) -> list[str]:
    """What is wrong with the field view's start for a penalty log (empty: right): only our
    goal (at the left) in view, large: its posts (1400 mm apart) span over 40 % of the view's
    height (the whole field's 4800 mm tall view would show them at 29 %)."""
    miss = []
    if a["yellow_x"][1] > 0.4:
        miss.append(f"a goal in the right part of the field view (yellow up to {a['yellow_x'][1]:.0%} of its width)")
    if a["yellow_h"] < 0.4:
        miss.append(f"the goal spans only {a['yellow_h']:.0%} of the view's height: not zoomed to the goal's end")
    return miss


def layout_problems(rrd: Path) -> list[str]:
    """What the served recording's saved layout and styling get wrong (empty: nothing): the
    field view starts at our goal's end, every time series hides its legend, and every
    uncertainty outline wider than 2 x 500 mm is faint (alpha <= 80, under 1 px)."""
    miss = []
    views = synthetic.read_views(rrd).values()
    (field,) = [v for v in views if v["name"] == "Field"]
    x = field["VisualBounds2D:range"]["x_range"]
    if not (x[0] <= -(SPL2011.length_mm / 2 + SPL2011.goal_depth_mm) and x[1] < SPL2011.length_mm / 2 - SPL2011.box_depth_mm):
        miss.append(f"field view x range {x}: not our goal's end")
    shown = [v["name"] for v in views if v["class"] == "TimeSeries" and v.get("PlotLegend:visible") is not False]
    if shown:
        miss.append(f"legends shown in {shown}")
    large = 0
    for ent, rows in synthetic.read_entities(rrd).items():
        if not ent.endswith(("/cov", "/var")):
            continue
        for t, row in rows.items():
            for strip, colour, width in zip(row["strips"], row["colors"], row["radii"]):
                pts = np.asarray(strip)
                if (pts.max(0) - pts.min(0)).max() / 2 > draw.FAINT_RADIUS_MM:
                    large += 1
                    if colour & 0xFF > 80 or abs(width) >= 1.0:
                        miss.append(f"{ent} at {t / 1e9:.3f} s: large but drawn bold ({colour:#010x}, {width})")
    if large == 0:
        miss.append("no uncertainty outline wider than the faint limit (nothing checked)")
    return miss[:10]


def field_drawn(a: dict) -> list[str]:
    """What is missing for the field view to count as drawn (empty: drawn)."""
    miss = []
    page = a["size"][0] * a["size"][1]
    if a["page_std"] < 5:
        miss.append(f"page blank (std {a['page_std']:.1f})")
    if a["field_box"] is None or a["field_px"] < 0.1 * page:
        miss.append(f"no field view: {a['green_px']} FIELD_GREEN pixels")
        return miss
    if a["field_std"] < 5 or a["field_colours"] < 8:
        miss.append(f"field view blank (std {a['field_std']:.1f}, {a['field_colours']} colours)")
    if a["field_green_frac"] < 0.3:
        miss.append(f"field view only {a['field_green_frac']:.0%} FIELD_GREEN")
    if a["white_px"] < 1500:        # markings, box, centre circle, spots (static)
        miss.append(f"only {a['white_px']} LINE_WHITE pixels")
    if a["yellow_px"] < 60:         # goals and posts (static)
        miss.append(f"only {a['yellow_px']} GOAL_YELLOW pixels")
    if a["robot_px"] < 20:          # the goalie's pose (temporal data; seen: 54)
        miss.append(f"only {a['robot_px']} pixels of robot 1's colour")
    if a["data_px"] < 200:          # ball estimates, ellipses, ranges (temporal; seen: ~2,600)
        miss.append(f"only {a['data_px']} pixels of the replayed data's colours")
    return miss


# ---------------------------------------------------------------- console

# Console messages that fail the test: decoding problems at warning or error level
# (debug lines name modules such as re_log_encoding::decoder for routine work), Rust
# panics and wasm traps printed as errors. Page errors (uncaught exceptions) always fail.
_DECODE = re.compile(r"decod", re.I)
_FATAL = re.compile(r"panicked at|uncaught|RuntimeError|unreachable executed|out of memory", re.I)


def bad_messages(console: list[tuple[str, str]], page_errors: list[str]) -> list[str]:
    bad = [f"page error: {e}" for e in page_errors]
    for kind, text in console:
        if kind in ("error", "warning") and _DECODE.search(text):
            bad.append(f"console {kind}: {text[:500]}")
        elif kind == "error" and _FATAL.search(text):
            bad.append(f"console {kind}: {text[:500]}")
    return bad


# ---------------------------------------------------------------- the test


def test_served_replay_in_headless_chromium(tmp_path):
    exe = _prerequisites()
    from playwright.sync_api import sync_playwright

    t0 = time.monotonic()
    log = tmp_path / "pen.mcap"
    sim = subprocess.run(_offnao("sim", "penalty", "--shots", "2", "--seed", "1", "--out", str(log)),
                         capture_output=True, text=True, timeout=120)
    assert sim.returncode == 0 and log.exists(), sim.stderr

    port = _free_port()
    served = tmp_path / "served.rrd"
    server = Server(log, port, tmp_path / "serve.stderr", "--rrd", str(served))
    console: list[tuple[str, str]] = []
    page_errors: list[str] = []
    blocked: list[str] = []
    shot = tmp_path / "viewer.png"
    a: dict = {}
    try:
        url = server.wait_url(URL_TIMEOUT_S)
        assert url.startswith(f"http://127.0.0.1:{port}/"), url
        t_url = time.monotonic() - t0
        with sync_playwright() as pw:
            ctx = pw.chromium.launch_persistent_context(
                str(tmp_path / "chromium-profile"),  # a new empty --user-data-dir
                executable_path=exe, headless=True, args=CHROMIUM_ARGS, viewport=VIEWPORT)
            try:
                # the viewer asks for fonts, release notes, examples and telemetry on the
                # internet; keep the test on loopback (and quick where DNS hangs)
                ctx.route(re.compile(r"^(?!https?://127\.0\.0\.1[:/]).*"),
                          lambda route: (blocked.append(route.request.url), route.abort()))
                page = ctx.pages[0] if ctx.pages else ctx.new_page()
                page.on("console", lambda m: console.append((m.type, m.text)))
                page.on("pageerror", lambda e: page_errors.append(str(e)))
                page.goto(url, wait_until="load", timeout=60_000)
                deadline = time.monotonic() + LOAD_TIMEOUT_S
                missing = ["not polled yet"]
                while time.monotonic() < deadline:
                    time.sleep(POLL_S)
                    a = analyse(page.screenshot())
                    missing = field_drawn(a)
                    if not missing or page_errors:
                        break
                t_drawn = time.monotonic() - t0
                if not missing:
                    time.sleep(3.0)  # let the remaining panels settle for the screenshot
                png = page.screenshot(path=str(shot))
                a = analyse(png)
                missing = field_drawn(a)
            finally:
                ctx.close()
    finally:
        server.stop()
    print(f"\nbrowser test: URL after {t_url:.1f} s, drawn after {t_drawn:.1f} s, "
          f"total {time.monotonic() - t0:.1f} s; screenshot {shot}; {a}")
    if os.environ.get("OFFNAO_BROWSER_SCREENSHOT") and shot.exists():
        shutil.copyfile(shot, os.environ["OFFNAO_BROWSER_SCREENSHOT"])
    if blocked:
        print(f"blocked requests off loopback: {sorted(set(blocked))}")
    errors = [t for k, t in console if k == "error"]
    if errors:
        print(f"console errors not counted as failures ({len(errors)}):")
        for t in errors[:20]:
            print("  ", t[:200])

    assert not _listening(port), f"the web viewer on port {port} is still up after stopping offnao"
    bad = bad_messages(console, page_errors)
    assert not bad, "the viewer page logged errors:\n" + "\n".join(bad[:20])
    assert not missing, f"field view not drawn within {LOAD_TIMEOUT_S:.0f} s: {missing}; {a}; see {shot}"
    wrong = at_our_goal(a) + layout_problems(served)
    assert not wrong, f"the penalty log's view: {wrong}; see {shot}"


# ---------------------------------------------------------------- the checks themselves (no browser)


def test_console_filter_is_precise():
    noise = [("debug", "DEBUG re_log_encoding::decoder: decoded 12 messages"),
             ("error", "Failed to load resource: net::ERR_FAILED"),
             ("error", "TypeError: Failed to fetch"),
             ("warning", " WARN egui_wgpu: Software rasterizer detected - loss of performance expected."),
             ("warning", "[.WebGL-0x1]GL Driver Message (OpenGL, Performance): GPU stall due to ReadPixels"),
             ("warning", ' WARN re_entity_db::entity_db: Timeline "time" not found')]
    assert bad_messages(noise, []) == []
    assert bad_messages([("error", "ERROR re_grpc_client: Failed to decode message: bad chunk")], [])
    assert bad_messages([("warning", " WARN re_log_encoding: Decoding error: truncated")], [])
    assert bad_messages([("error", "panicked at crates/re_viewer/src/app.rs:1:1")], [])
    assert bad_messages([], ["TypeError: x is undefined"])


def test_blank_and_field_only_pages_are_not_drawn():
    import cv2
    blank = np.full((900, 1400, 3), 255, np.uint8)
    assert field_drawn(analyse(cv2.imencode(".png", blank)[1].tobytes()))
    field = blank.copy()  # the green field with its lines but no replayed data
    field[60:600, 200:740] = draw.FIELD_GREEN[::-1]
    field[100:560:40, 220:720] = draw.LINE_WHITE[::-1]
    field[300:360, 200:206] = draw.GOAL_YELLOW[::-1]
    miss = field_drawn(analyse(cv2.imencode(".png", field)[1].tobytes()))
    assert any("robot 1" in m for m in miss) and any("replayed data" in m for m in miss), miss


def test_goal_end_check_tells_the_whole_field_from_our_end():
    import cv2
    page = np.full((900, 1400, 3), 255, np.uint8)
    page[60:560, 0:840] = draw.FIELD_GREEN[::-1]
    whole = page.copy()                                   # both goals, 1400 of 4800 mm tall
    whole[240:380, 20:60] = whole[240:380, 780:820] = draw.GOAL_YELLOW[::-1]
    ours = page.copy()                                    # our goal only, 1400 of 2800 mm tall
    ours[185:435, 10:80] = draw.GOAL_YELLOW[::-1]
    png = [analyse(cv2.imencode(".png", img)[1].tobytes()) for img in (whole, ours)]
    assert len(at_our_goal(png[0])) == 2 and at_our_goal(png[1]) == []
