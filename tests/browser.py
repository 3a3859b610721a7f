"""A minimal Chrome DevTools Protocol (CDP) client over a pipe, for the tests that drive HTML pages.

Tests that check the self-contained, offline HTML pages (three.js / WebGL, opened as ``file://``)
use this module to open them in headless Chromium, run JavaScript in them, take PNG screenshots and
check that the browser console holds no error. It needs nothing but the standard library and a
Chromium (or Chrome) executable.

There is no network involved: Chromium is started with ``--remote-debugging-pipe`` and speaks CDP
over two inherited file descriptors, as Puppeteer's pipe transport does. The child reads commands
on its fd 3 and writes responses and events on its fd 4; every message is one JSON document ended
by a NUL byte. No port is opened and no websocket is used. Popen starts a few lines of Python
(:data:`_REAPER`) that puts the pipes on fd 3 and 4 of the child it execs Chromium in, and reaps
whatever processes Chromium leaves behind, so that no zombie outlives :meth:`Browser.close`.

Every read from the pipe honours a deadline (``select``), so a hung or crashed browser fails a
test with a clear ``TimeoutError`` / ``RuntimeError`` instead of hanging pytest. Events that arrive
while a response is awaited (console messages, exceptions, load events) are dispatched to their
page, never lost; they are read only while a call waits, or when ``console_errors`` /
``console_messages`` is read (the client is single-threaded: use a browser from one thread).
Chromium's own (noisy) stderr goes to a log file in the browser's temporary directory, so it can
never block the browser; its tail is quoted when Chromium dies or does not start.

Typical use::

    with Browser() as browser:
        page = browser.open("viewer.html")
        page.wait_for("window.viewerReady === true")
        page.evaluate("setFrame(10)")
        png = page.screenshot(tmp_path / "frame10.png")
        assert page.console_errors == []

WebGL runs in software (SwiftShader through ANGLE), which works without a GPU or a display.
Starting a browser and loading its first WebGL page takes a second or two: share one browser
between the tests of a module (a module-scoped fixture) and open a page per test.
"""

from __future__ import annotations

import base64
import contextlib
import errno
import fcntl
import json
import os
import re
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["Browser", "Page", "find_chromium", "CHROMIUM_FLAGS"]

#: Names looked up on ``PATH`` by :func:`find_chromium`, in order.
EXECUTABLE_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")

#: Flags every browser is started with (besides the profile directory and the window size).
CHROMIUM_FLAGS = (
    # Headless, driven over the fd 3 / fd 4 pipe.
    "--headless=new",
    "--remote-debugging-pipe",
    # Containers often run as root, where the sandbox cannot start; the GPU process has its own.
    "--no-sandbox",
    "--disable-gpu-sandbox",
    # Software WebGL: ANGLE on SwiftShader; SwiftShader-backed WebGL is opt-in since Chrome 137.
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    # A small /dev/shm (64 MB in Docker) crashes renderers; use the temp dir instead.
    "--disable-dev-shm-usage",
    # Pages are local files that load their neighbours (textures, data, modules).
    "--allow-file-access-from-files",
    # Reproducible screenshots: one device pixel per CSS pixel, no scroll bars.
    "--force-device-scale-factor=1",
    "--hide-scrollbars",
    # No first-run UI, no background work or network calls of the browser's own, no prompts.
    "--no-first-run",
    "--no-default-browser-check",
    "--no-service-autorun",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-default-apps",
    "--disable-extensions",
    "--disable-sync",
    "--disable-breakpad",
    "--disable-crash-reporter",
    "--disable-client-side-phishing-detection",
    "--disable-domain-reliability",
    "--disable-features=Translate,MediaRouter,OptimizationHints,AutofillServerCommunication,"
    "CertificateTransparencyComponentUpdater,InterestFeedContentSuggestions",
    "--metrics-recording-only",
    "--password-store=basic",
    "--use-mock-keychain",
    "--mute-audio",
    "--disable-popup-blocking",
    "--disable-prompt-on-repost",
    "--disable-hang-monitor",
    # Pages keep rendering (requestAnimationFrame, timers) however the browser judges them visible.
    "--disable-background-timer-throttling",
    "--disable-backgrounding-occluded-windows",
    "--disable-renderer-backgrounding",
    "--disable-ipc-flooding-protection",
)

_READ_CHUNK = 1 << 20
_URL_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]+:")  # two letters at least: not a drive letter
_STDERR_TAIL = 4000


def find_chromium() -> str | None:
    """The path of a Chromium or Chrome executable on ``PATH``, or None if there is none."""
    for name in EXECUTABLE_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def _to_url(path_or_url: str | os.PathLike) -> str:
    """A URL as it is (``file:``, ``http:``, ``about:``, ``data:`` ...), else a local path as ``file://``."""
    if isinstance(path_or_url, str) and _URL_SCHEME.match(path_or_url):
        return path_or_url
    return Path(path_or_url).resolve().as_uri()


def _remote_value(obj: dict) -> Any:
    """The Python value of a CDP ``RemoteObject`` obtained with ``returnByValue``."""
    if "unserializableValue" in obj:
        text = obj["unserializableValue"]
        if text.endswith("n"):  # BigInt
            return int(text[:-1])
        return float(text)  # NaN, Infinity, -Infinity, -0
    return obj.get("value")


def _describe(obj: dict) -> str:
    """A short text for a console argument (a CDP ``RemoteObject``): ``{a: 1}``, ``[1, 2]`` ..."""
    if "value" in obj:
        value = obj["value"]
        return value if isinstance(value, str) else json.dumps(value)
    if "unserializableValue" in obj:
        return obj["unserializableValue"]
    preview = obj.get("preview") or {}
    if preview.get("type") == "object" and preview.get("subtype") in (None, "array") \
            and "properties" in preview:
        items = [(item.get("name"), item.get("value", item.get("type", "?")))
                 for item in preview["properties"]]
        more = ", …" if preview.get("overflow") else ""
        if preview.get("subtype") == "array":
            return "[" + ", ".join(value for _, value in items) + more + "]"
        return "{" + ", ".join(f"{name}: {value}" for name, value in items) + more + "}"
    if "description" in obj:
        return obj["description"]
    return obj.get("type", "?")


def _one_line(text: str) -> str:
    return " | ".join(part.strip() for part in str(text).splitlines() if part.strip())


def _location(url: str | None, line: int | None = None, column: int | None = None) -> str:
    """`` (url:line:column)`` with 1-based line and column (CDP's are 0-based), or empty."""
    if not url:
        return ""
    where = url
    if line is not None:
        where += f":{line + 1}"
        if column is not None:
            where += f":{column + 1}"
    return f" ({where})"


# The process Popen starts: it puts the pipes on fd 3 and 4 of a forked child that execs Chromium,
# and reaps every process Chromium leaves. Chromium's helpers (crashpad's handlers, the zygotes)
# outlive the browser process or are double-forked; without a reaper they end as zombies wherever
# PID 1 does not reap (as in many containers). As a child subreaper this process inherits them,
# waits for them (SIGKILL after a grace second once Chromium is gone, or at once on SIGTERM), then
# exits with Chromium's exit code. It dies with the test process (PR_SET_PDEATHSIG), and so does
# Chromium with it, so even a SIGKILLed pytest leaves no browser behind.
_REAPER = r"""
import ctypes, os, signal, sys, time
parent, command_fd, reply_fd = map(int, sys.argv[1:4])
argv = sys.argv[4:]
try:
    prctl = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):
    prctl = lambda *args: -1
prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
if os.getppid() != parent:
    sys.exit(1)
prctl(36, 1, 0, 0, 0)  # PR_SET_CHILD_SUBREAPER
chromium = os.fork()
if chromium == 0:
    try:
        os.dup2(command_fd, 3)  # the copies are inheritable
        os.dup2(reply_fd, 4)
        os.close(command_fd)
        os.close(reply_fd)
        prctl(1, signal.SIGKILL, 0, 0, 0)
        os.execv(argv[0], argv)
    except OSError as error:
        print(f"cannot run {argv[0]}: {error}", file=sys.stderr, flush=True)
    finally:
        os._exit(127)
os.close(command_fd)  # only Chromium holds the pipes: its death is an end of file to the test
os.close(reply_fd)

def kill_children(*_):
    me = str(os.getpid())
    for name in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{name}/stat") as stat:
                if stat.read().rsplit(")", 1)[1].split()[1] == me:
                    os.kill(int(name), signal.SIGKILL)
        except (OSError, IndexError):
            pass

signal.signal(signal.SIGTERM, kill_children)
code, grace = 1, None
while True:
    try:
        pid, status = os.waitpid(-1, 0 if grace is None else os.WNOHANG)
    except ChildProcessError:
        break
    if pid == chromium:
        code = os.waitstatus_to_exitcode(status)
        code = 128 - code if code < 0 else code
        grace = time.monotonic() + 1.0
    elif pid == 0:
        if time.monotonic() > grace:
            kill_children()
            grace = float("inf")
        time.sleep(0.02)
sys.exit(code)
"""


def _wait_exited(pid: int, timeout: float) -> bool:
    """Wait up to ``timeout`` s for child ``pid`` to exit, without reaping it; True if it did."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            if os.waitid(os.P_PID, pid, os.WEXITED | os.WNOWAIT | os.WNOHANG) is not None:
                return True
        except ChildProcessError:
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.02)


class Page:
    """One browser tab (a CDP target with its own flattened session); made by :meth:`Browser.open`."""

    def __init__(self, browser: Browser, target_id: str, session_id: str):
        self._browser = browser
        self.target_id = target_id
        self.session_id = session_id
        self.url: str | None = None
        self._messages: list[str] = []
        self._errors: list[str] = []
        self._lifecycle: set[tuple[str, str]] = set()  # (loaderId, name)
        self.crashed = False
        self.closed = False

    # -- events --------------------------------------------------------------------------------

    def _on_event(self, method: str, params: dict) -> None:
        if method == "Runtime.consoleAPICalled":
            kind = params.get("type", "log")
            text = " ".join(_describe(arg) for arg in params.get("args", []))
            if kind == "assert":
                text = "Assertion failed" + (f": {text}" if text else "")
            frames = (params.get("stackTrace") or {}).get("callFrames") or []
            where = _location(frames[0].get("url"), frames[0].get("lineNumber"),
                              frames[0].get("columnNumber")) if frames else ""
            self._record(f"console.{kind}: {_one_line(text)}{where}", kind in ("error", "assert"))
        elif method == "Runtime.exceptionThrown":
            details = params.get("exceptionDetails", {})
            exception = details.get("exception") or {}
            text = (exception.get("description") or _describe(exception)) if exception else ""
            text = (text.splitlines() or [""])[0]  # "Error: y" without the stack
            head = details.get("text", "Uncaught")
            message = f"{head} {text}".strip() if text and text not in head else head
            where = _location(details.get("url"), details.get("lineNumber"), details.get("columnNumber"))
            self._record(f"exception: {_one_line(message)}{where}", True)
        elif method == "Log.entryAdded":
            entry = params.get("entry", {})
            level = entry.get("level", "info")
            where = _location(entry.get("url"), entry.get("lineNumber"))
            text = f"log.{level} [{entry.get('source', '?')}]: {_one_line(entry.get('text', ''))}{where}"
            self._record(text, level == "error")
        elif method == "Page.lifecycleEvent":
            self._lifecycle.add((params.get("loaderId", ""), params.get("name", "")))
        elif method in ("Inspector.targetCrashed", "Target.targetCrashed"):
            self.crashed = True
            self._record("exception: the page's renderer crashed", True)

    def _record(self, text: str, is_error: bool) -> None:
        self._messages.append(text)
        if is_error:
            self._errors.append(text)

    @property
    def console_errors(self) -> list[str]:
        """Every console.error, failed console.assert, uncaught exception and error-level log entry
        since the page was opened, each as a readable one-line string."""
        self._browser._pump()
        return list(self._errors)

    @property
    def console_messages(self) -> list[str]:
        """Every console message (any level), exception and log entry since the page was opened."""
        self._browser._pump()
        return list(self._messages)

    # -- commands ------------------------------------------------------------------------------

    def send(self, method: str, params: dict | None = None, timeout: float | None = None) -> dict:
        """Send a raw CDP command to this page's session; returns its ``result``."""
        if self.closed:
            raise RuntimeError(f"{method}: the page is closed")
        return self._browser.send(method, params, session_id=self.session_id, timeout=timeout,
                                  page=self)

    def navigate(self, path_or_url: str | os.PathLike, timeout: float | None = None) -> None:
        """Load ``path_or_url`` (a local path or a URL) and wait for its load event."""
        url = _to_url(path_or_url)
        deadline = self._browser._deadline(timeout)
        result = self.send("Page.navigate", {"url": url}, timeout=deadline - time.monotonic())
        if result.get("errorText"):
            raise RuntimeError(f"navigation to {url} failed: {result['errorText']}")
        loader = result.get("loaderId")
        if loader:  # else a same-document navigation (only the fragment changed): no load event
            self._browser._wait_until(lambda: (loader, "load") in self._lifecycle, deadline,
                                      f"the load event of {url}", page=self)
        self.url = url

    def evaluate(self, expression: str, await_promise: bool = True, timeout: float | None = None) -> Any:
        """The value (by JSON) of the JavaScript ``expression``, after awaiting it if it is a promise.

        Raises RuntimeError with the exception's text if the expression throws (or the promise
        rejects), TimeoutError if no answer comes in ``timeout`` seconds (the browser's by default).
        """
        result = self.send("Runtime.evaluate", {
            "expression": expression,
            "returnByValue": True,
            "awaitPromise": await_promise,
            "userGesture": True,
        }, timeout=timeout)
        details = result.get("exceptionDetails")
        if details:
            exception = details.get("exception") or {}
            text = (exception.get("description") or _describe(exception)) if exception else ""
            raise RuntimeError(f"JavaScript error in {expression!r}: {text or details.get('text')}")
        return _remote_value(result.get("result", {}))

    def wait_for(self, expression: str, timeout: float = 30.0, interval: float = 0.05) -> Any:
        """Poll the JavaScript ``expression`` until it is truthy and return its value.

        An expression that throws counts as not yet true (a global the page has not defined yet).
        Raises TimeoutError after ``timeout`` seconds, quoting the last value or error.
        """
        deadline = time.monotonic() + timeout
        last: str = "never evaluated"
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            try:
                value = self.evaluate(expression, await_promise=True, timeout=remaining)
            except RuntimeError as error:
                if self.crashed or self.closed or self._browser._eof:
                    raise
                last = f"raised {error}"
            except TimeoutError:
                last = "the page did not answer (busy or hung)"
                break
            else:
                if value:
                    return value
                last = f"was {value!r}"
            time.sleep(min(interval, max(0.0, deadline - time.monotonic())))
        raise TimeoutError(f"wait_for({expression!r}) still false after {timeout:g} s: last {last}")

    def screenshot(self, path: str | os.PathLike | None = None, settle: bool = True,
                   timeout: float | None = None) -> bytes:
        """A PNG of the viewport, written to ``path`` (if given) and returned.

        With ``settle`` it first waits two animation frames so what the page just drew (a WebGL
        render after a call) is composited before the capture.
        """
        if settle:
            self.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))",
                          timeout=timeout)
        result = self.send("Page.captureScreenshot", {"format": "png", "fromSurface": True},
                           timeout=timeout)
        data = base64.b64decode(result["data"])
        if path is not None:
            Path(path).write_bytes(data)
        return data

    def webgl_info(self) -> dict | None:
        """``{"context", "vendor", "renderer", "version"}`` of a fresh WebGL context, or None."""
        return self.evaluate("""(() => {
            const canvas = document.createElement('canvas');
            for (const name of ['webgl2', 'webgl']) {
                const gl = canvas.getContext(name);
                if (!gl) continue;
                const debug = gl.getExtension('WEBGL_debug_renderer_info');
                return {
                    context: name,
                    vendor: gl.getParameter(debug ? debug.UNMASKED_VENDOR_WEBGL : gl.VENDOR),
                    renderer: gl.getParameter(debug ? debug.UNMASKED_RENDERER_WEBGL : gl.RENDERER),
                    version: gl.getParameter(gl.VERSION),
                };
            }
            return null;
        })()""")

    def close(self) -> None:
        """Close this tab (the browser stays)."""
        if not self.closed:
            with contextlib.suppress(RuntimeError, TimeoutError):
                self._browser.send("Target.closeTarget", {"targetId": self.target_id}, timeout=5.0)
            self.closed = True
            self._browser._pages.pop(self.session_id, None)

    def __enter__(self) -> Page:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Browser:
    """A headless Chromium driven over ``--remote-debugging-pipe``; use it as a context manager.

    ``timeout`` (seconds) bounds the launch and every command and wait that is not given its own.
    """

    def __init__(self, executable: str | None = None, width: int = 1280, height: int = 720,
                 timeout: float = 60.0, extra_args: tuple[str, ...] = ()):
        found = shutil.which(executable) if executable else find_chromium()
        if not found:
            raise FileNotFoundError(f"no executable {executable}" if executable else
                                    f"no Chromium or Chrome on PATH ({', '.join(EXECUTABLE_NAMES)})")
        self.executable = found
        self.width, self.height, self.timeout = int(width), int(height), float(timeout)
        self._pages: dict[str, Page] = {}
        self._responses: dict[int, dict] = {}
        self._waiting: set[int] = set()
        self._next_id = 0
        self._buffer = bytearray()
        self._scan = 0  # where to look for the next NUL in _buffer
        self._eof = False
        self._process: subprocess.Popen | None = None
        self._read_fd = self._write_fd = -1
        self._tmpdir = tempfile.mkdtemp(prefix="cdp-browser-")
        self._stderr_path = os.path.join(self._tmpdir, "chromium-stderr.log")
        try:
            self._launch(tuple(extra_args))
            try:
                self.version = self.send("Browser.getVersion")
            except TimeoutError as error:
                tail = self._stderr_tail()
                raise TimeoutError(f"{error} (at launch); its stderr ends with:\n{tail}") from None
        except BaseException:
            self.close()
            raise

    # -- process -------------------------------------------------------------------------------

    def _launch(self, extra_args: tuple[str, ...]) -> None:
        args = [
            self.executable,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={os.path.join(self._tmpdir, 'profile')}",
            f"--window-size={self.width},{self.height}",
            *extra_args,
            "about:blank",
        ]
        # Chromium reads commands on its fd 3 and writes replies on its fd 4. The reaper gets the
        # child's ends (pass_fds) and dup2s them onto 3 and 4 in the child that execs Chromium;
        # our ends stay close-on-exec. All are kept above 4 so the dup2 calls cannot clobber them.
        fds = [*os.pipe(), *os.pipe()]
        high = [fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 5) for fd in fds]
        for fd in fds:
            os.close(fd)
        command_in, command_out, reply_in, reply_out = high
        self._read_fd, self._write_fd = reply_in, command_out
        os.set_blocking(command_out, False)
        # Chromium keeps its crash reports and caches under the XDG directories, not the profile:
        # point them into the temporary directory too, so a run leaves nothing in $HOME.
        env = dict(os.environ, XDG_CONFIG_HOME=os.path.join(self._tmpdir, "config"),
                   XDG_CACHE_HOME=os.path.join(self._tmpdir, "cache"))
        try:
            with open(self._stderr_path, "wb") as log:
                self._process = subprocess.Popen(
                    [sys.executable, "-I", "-S", "-c", _REAPER, str(os.getpid()),
                     str(command_in), str(reply_out), *args],
                    stdin=subprocess.DEVNULL,
                    stdout=log,  # Chromium's noise goes to a file: it can never block on it
                    stderr=log,
                    pass_fds=(command_in, reply_out),
                    start_new_session=True,  # one process group, killed as a whole if need be
                    cwd=self._tmpdir,
                    env=env,
                )
        finally:
            os.close(command_in)
            os.close(reply_out)

    def _stderr_tail(self) -> str:
        try:
            with open(self._stderr_path, "rb") as log:
                log.seek(0, os.SEEK_END)
                log.seek(max(0, log.tell() - _STDERR_TAIL))
                return log.read().decode("utf-8", "replace").strip()
        except OSError:
            return ""

    def _dead(self, why: str) -> RuntimeError:
        code = None
        if self._process is not None:
            with contextlib.suppress(subprocess.TimeoutExpired):
                code = self._process.wait(timeout=2.0)
        tail = self._stderr_tail()
        return RuntimeError(f"Chromium {why} (exit code {code}); its stderr ends with:\n{tail}")

    # -- transport -----------------------------------------------------------------------------

    def _deadline(self, timeout: float | None) -> float:
        return time.monotonic() + (self.timeout if timeout is None else timeout)

    def _write(self, data: bytes, deadline: float) -> None:
        view = memoryview(data)
        while view:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError("Chromium did not take a command in time (the pipe is full)")
            # Keep reading while writing, so neither side can block on a full pipe.
            readable, writable, _ = select.select([self._read_fd], [self._write_fd], [], remaining)
            if readable:
                self._read_available()
            if writable:
                try:
                    view = view[os.write(self._write_fd, view):]
                except BlockingIOError:
                    continue
                except BrokenPipeError:
                    raise self._dead("closed its command pipe") from None

    def _read_available(self) -> None:
        """Read what the pipe holds (the caller saw it readable) and dispatch whole messages."""
        try:
            chunk = os.read(self._read_fd, _READ_CHUNK)
        except OSError as error:
            if error.errno in (errno.EAGAIN, errno.EINTR):
                return
            raise
        if not chunk:
            self._eof = True
            raise self._dead("closed its end of the pipe")
        self._buffer += chunk
        while True:
            end = self._buffer.find(b"\0", self._scan)
            if end < 0:
                self._scan = len(self._buffer)
                return
            raw = bytes(self._buffer[:end])
            del self._buffer[: end + 1]
            self._scan = 0
            self._dispatch(json.loads(raw))

    def _dispatch(self, message: dict) -> None:
        if "id" in message:
            if message["id"] in self._waiting:  # late answers to timed-out commands are dropped
                self._responses[message["id"]] = message
            return
        method, params = message.get("method", ""), message.get("params", {})
        page = self._pages.get(message.get("sessionId") or params.get("sessionId", ""))
        if page is None and method == "Target.targetCrashed":
            page = next((p for p in self._pages.values() if p.target_id == params.get("targetId")), None)
        if page is not None:
            if method == "Target.detachedFromTarget":
                page.closed = True
            else:
                page._on_event(method, params)

    def _wait_until(self, done, deadline: float, what: str, page: Page | None = None) -> None:
        """Read and dispatch messages until ``done()``; TimeoutError at ``deadline``."""
        start = time.monotonic()
        while not done():
            if page is not None and (page.crashed or page.closed):
                raise RuntimeError(f"the page {'crashed' if page.crashed else 'was closed'} "
                                   f"while waiting for {what}")
            if self._eof:
                raise self._dead("closed its end of the pipe")
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f"no {what} from Chromium in {time.monotonic() - start:.3g} s")
            readable, _, _ = select.select([self._read_fd], [], [], remaining)
            if readable:
                self._read_available()

    def _pump(self) -> None:
        """Dispatch whatever messages have already arrived, without waiting."""
        if self._read_fd < 0 or self._eof:
            return
        with contextlib.suppress(RuntimeError):  # a dead browser: the messages so far stand
            while select.select([self._read_fd], [], [], 0)[0]:
                self._read_available()

    def send(self, method: str, params: dict | None = None, session_id: str | None = None,
             timeout: float | None = None, page: Page | None = None) -> dict:
        """Send a raw CDP command (to the browser, or to a page's session) and return its ``result``.

        Raises RuntimeError if Chromium answers with an error or dies, TimeoutError if it does not
        answer in ``timeout`` seconds (the browser's by default).
        """
        if self._process is None or self._read_fd < 0:
            raise RuntimeError(f"{method}: the browser is closed")
        deadline = self._deadline(timeout)
        self._next_id += 1
        ident = self._next_id
        message: dict[str, Any] = {"id": ident, "method": method, "params": params or {}}
        if session_id:
            message["sessionId"] = session_id
        self._waiting.add(ident)
        try:
            self._write(json.dumps(message).encode() + b"\0", deadline)
            self._wait_until(lambda: ident in self._responses, deadline,
                             f"answer to {method}", page=page)
            response = self._responses.pop(ident)
        finally:
            self._waiting.discard(ident)
            self._responses.pop(ident, None)
        if "error" in response:
            error = response["error"]
            detail = f" ({error['data']})" if error.get("data") else ""
            raise RuntimeError(f"{method} failed: {error.get('message')}{detail}")
        return response.get("result", {})

    # -- pages ---------------------------------------------------------------------------------

    def open(self, path_or_url: str | os.PathLike, timeout: float | None = None) -> Page:
        """A new tab showing ``path_or_url`` (a local path or a URL), once its load event fired.

        The Runtime, Log and Page domains are enabled before the navigation, so the console
        messages and exceptions of the page's first scripts are caught.
        """
        deadline = self._deadline(timeout)
        left = lambda: deadline - time.monotonic()  # noqa: E731
        target = self.send("Target.createTarget", {"url": "about:blank"}, timeout=left())["targetId"]
        try:
            session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True},
                                timeout=left())["sessionId"]
        except BaseException:
            with contextlib.suppress(Exception):
                self.send("Target.closeTarget", {"targetId": target}, timeout=5.0)
            raise
        page = Page(self, target, session)
        self._pages[session] = page
        try:
            page.send("Page.enable", timeout=left())
            page.send("Page.setLifecycleEventsEnabled", {"enabled": True}, timeout=left())
            page.send("Runtime.enable", timeout=left())
            page.send("Log.enable", timeout=left())
            page.send("Emulation.setDeviceMetricsOverride", {
                "width": self.width, "height": self.height, "deviceScaleFactor": 1, "mobile": False,
            }, timeout=left())
            page.navigate(path_or_url, timeout=left())
        except BaseException:
            page.close()
            raise
        return page

    # -- lifetime ------------------------------------------------------------------------------

    def close(self) -> None:
        """Quit Chromium (``Browser.close``; after 5 s the reaper SIGKILLs it, after 3 s more its
        process group is SIGKILLed), reap it and remove its temporary directory. Safe to call more
        than once, and after any error."""
        process, self._process = self._process, None
        try:
            if process is not None and not _wait_exited(process.pid, 0.0):
                if self._write_fd >= 0 and not self._eof:
                    with contextlib.suppress(Exception):  # Chromium's own orderly shutdown
                        self._write(json.dumps({"id": 0, "method": "Browser.close"}).encode() + b"\0",
                                    time.monotonic() + 1.0)
                if not _wait_exited(process.pid, 5.0):
                    with contextlib.suppress(ProcessLookupError):
                        process.terminate()  # the reaper SIGKILLs everything it knows of
                    _wait_exited(process.pid, 3.0)
            if process is not None:
                # Until it is reaped, the leader (even a zombie) keeps its group id from reuse.
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(process.pid, signal.SIGKILL)  # whatever is left in its group
                process.wait()
        finally:
            for fd in (self._read_fd, self._write_fd):
                if fd >= 0:
                    with contextlib.suppress(OSError):
                        os.close(fd)
            self._read_fd = self._write_fd = -1
            for page in self._pages.values():
                page.closed = True
            self._pages.clear()
            shutil.rmtree(self._tmpdir, ignore_errors=True)

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        if getattr(self, "_process", None) is not None:
            with contextlib.suppress(Exception):
                self.close()
