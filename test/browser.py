"""A headless Chromium driven over the DevTools protocol (CDP) on a pipe, for the tests of the HTML pages.

`--remote-debugging-pipe` makes Chromium read protocol commands on fd 3 and write replies and events on fd 4
(NUL-separated JSON): no port, no extra Python package. A reader thread files every message: replies by id,
console errors and uncaught exceptions in `errors`. WebGL runs in software (SwiftShader): recent Chromium refuses
software WebGL without --enable-unsafe-swiftshader.

`find_chromium()` finds Debian's `chromium` or, as root with apt-get (CI runs `make test` as root on a clean
machine), installs it (`apt-get install -y chromium`, about a minute).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path

NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
         "--no-first-run", "--no-default-browser-check", "--disable-extensions", "--mute-audio",
         "--hide-scrollbars")


def _which() -> str | None:
    return next((path for path in map(shutil.which, NAMES) if path), None)


def find_chromium(log: Path | None = None) -> tuple[str | None, str]:
    """(the browser's path, how it was found) or (None, why not)."""
    found = _which()
    if found:
        return found, "found"
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        return None, "no chromium on PATH, and installing it needs root and apt-get"
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    output = []
    for command in (["apt-get", "update"], ["apt-get", "install", "-y", "chromium"]):
        result = subprocess.run(command, capture_output=True, text=True, env=env, timeout=900)
        output.append(f"$ {' '.join(command)}\n{result.stdout}\n{result.stderr}")
        if result.returncode != 0:
            break
    if log is not None:
        log.write_text("\n".join(output))
    found = _which()
    if found:
        return found, "installed with apt-get"
    return None, "apt-get did not install chromium:\n" + output[-1][-2000:]


class CDPError(RuntimeError):
    """A protocol command failed or did not answer in time."""


class Browser:
    """One headless Chromium with one page attached; `command` sends a CDP command to that page."""

    def __init__(self, executable: str, width: int = 1400, height: int = 900):
        self.profile = tempfile.TemporaryDirectory(prefix="aerial-cap-chromium-")
        to_browser_r, self._to_browser = os.pipe()
        self._from_browser, from_browser_w = os.pipe()
        # Chromium wants exactly fds 3 and 4: a shell moves the pipe ends there and execs the browser (bash: dash
        # takes single-digit fds only in redirections).
        argv = " ".join([executable, *FLAGS, f"--window-size={width},{height}", "--remote-debugging-pipe",
                         f"--user-data-dir={self.profile.name}", "about:blank"])
        self.stderr = open(Path(self.profile.name) / "stderr.log", "w+")
        self.process = subprocess.Popen(["bash", "-c", f"exec {argv} 3<&{to_browser_r} 4>&{from_browser_w}"],
                                        pass_fds=(to_browser_r, from_browser_w), stdin=subprocess.DEVNULL,
                                        stdout=subprocess.DEVNULL, stderr=self.stderr)
        os.close(to_browser_r)
        os.close(from_browser_w)
        self._next_id = 0
        self._replies: dict[int, dict] = {}
        self._events: list[dict] = []
        self._cond = threading.Condition()
        self.errors: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.session = None
        self.session = self._attach()
        # The viewport exactly W x H (--window-size alone leaves it smaller in headless mode).
        self.command("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1,
                     mobile=False)

    # ------------------------------------------------------------------ transport
    def _read(self) -> None:
        buffer = b""
        with os.fdopen(self._from_browser, "rb", buffering=0) as pipe:
            while True:
                chunk = pipe.read(1 << 16)
                if not chunk:
                    break
                buffer += chunk
                while b"\0" in buffer:
                    raw, buffer = buffer.split(b"\0", 1)
                    self._file(json.loads(raw))
        with self._cond:
            self._cond.notify_all()

    def _file(self, message: dict) -> None:
        with self._cond:
            if "id" in message:
                self._replies[message["id"]] = message
            else:
                self._events.append(message)
                error = _console_error(message)
                if error:
                    self.errors.append(error)
            self._cond.notify_all()

    def command(self, method: str, timeout: float = 60.0, page: bool = True, **params) -> dict:
        with self._cond:
            self._next_id += 1
            ident = self._next_id
        message = {"id": ident, "method": method, "params": params}
        if page and self.session is not None:
            message["sessionId"] = self.session
        os.write(self._to_browser, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout
        with self._cond:
            while ident not in self._replies:
                left = deadline - time.monotonic()
                if left <= 0 or self.process.poll() is not None:
                    raise CDPError(f"{method}: no reply within {timeout} s (browser exit {self.process.poll()}); "
                                   f"stderr: {self.stderr_text()[-1500:]}")
                self._cond.wait(min(left, 0.5))
            reply = self._replies.pop(ident)
        if "error" in reply:
            raise CDPError(f"{method}: {reply['error']}")
        return reply.get("result", {})

    def wait_event(self, method: str, timeout: float = 60.0) -> dict:
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for k, event in enumerate(self._events):
                    if event.get("method") == method:
                        return self._events.pop(k)
                left = deadline - time.monotonic()
                if left <= 0:
                    raise CDPError(f"no {method} within {timeout} s")
                self._cond.wait(min(left, 0.5))

    def _attach(self) -> str:
        deadline = time.monotonic() + 60.0
        while True:
            pages = [t for t in self.command("Target.getTargets", page=False)["targetInfos"] if t["type"] == "page"]
            if pages:
                break
            if time.monotonic() > deadline:
                raise CDPError("the browser opened no page")
            time.sleep(0.1)
        return self.command("Target.attachToTarget", page=False, targetId=pages[0]["targetId"],
                            flatten=True)["sessionId"]

    # ------------------------------------------------------------------ page helpers
    def open(self, url: str, timeout: float = 120.0) -> None:
        for domain in ("Page", "Runtime", "Log"):
            self.command(f"{domain}.enable")
        self.command("Page.navigate", url=url)
        self.wait_event("Page.loadEventFired", timeout)

    def evaluate(self, expression: str, timeout: float = 60.0):
        result = self.command("Runtime.evaluate", timeout=timeout, expression=expression, returnByValue=True,
                              awaitPromise=True)
        if "exceptionDetails" in result:
            raise CDPError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout: float, poll: float = 0.2):
        """Evaluate `expression` until it is truthy; its last value (or CDPError on the timeout)."""
        deadline = time.monotonic() + timeout
        while True:
            value = self.evaluate(expression)
            if value:
                return value
            if time.monotonic() > deadline:
                raise CDPError(f"{expression!r} still {value!r} after {timeout} s")
            time.sleep(poll)

    def screenshot(self, path: Path) -> Path:
        import base64
        data = self.command("Page.captureScreenshot", format="png")["data"]
        path.write_bytes(base64.b64decode(data))
        return path

    def click(self, x: float, y: float) -> None:
        for kind in ("mouseMoved", "mousePressed", "mouseReleased"):
            self.command("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", clickCount=1)

    def stderr_text(self) -> str:
        self.stderr.flush()
        return (Path(self.profile.name) / "stderr.log").read_text(errors="replace")

    def close(self) -> None:
        try:
            self.command("Browser.close", timeout=10.0, page=False)
        except (CDPError, OSError):
            pass
        try:
            self.process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        os.close(self._to_browser)
        self.stderr.close()
        self.profile.cleanup()


def _console_error(event: dict) -> str | None:
    """The text of a console error, an uncaught exception or an error log entry; None for anything else."""
    method, params = event.get("method"), event.get("params", {})
    if method == "Runtime.exceptionThrown":
        details = params.get("exceptionDetails", {})
        return "uncaught: " + (details.get("exception", {}).get("description") or details.get("text", "?"))
    if method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
        return "console.error: " + " ".join(str(a.get("value", a.get("description", ""))) for a in params["args"])
    if method == "Log.entryAdded" and params.get("entry", {}).get("level") == "error":
        entry = params["entry"]
        return f"log ({entry.get('source')}): {entry.get('text')} {entry.get('url', '')}"
    return None
