"""The line links of the hardware-in-the-loop harness: a policy process's pipes, or a serial device (or pty).

A link sends one line and reads one line back before a deadline, and never blocks past it:
`ProcessLink` starts a command with its stdin and stdout as pipes, `SerialLink` opens a
serial device in raw mode (a board on USB, or a pty standing in for one). Every failure is a
`LinkFault` naming what happened: the process exited (with its status), no answer before the
deadline, a line too long, the device gone.
"""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import time

__all__ = ["LinkFault", "ProcessLink", "SerialLink", "MAX_LINE"]

MAX_LINE = 65536
"""Longest line (bytes) a link accepts before it calls the answer garbage."""


class LinkFault(RuntimeError):
    """The policy's side of the link failed: it died, stalled past the deadline, or wrote garbage."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind  # "died", "stalled", "garbage", "io"


class _LineReader:
    """Lines from a non-blocking file descriptor, each before a deadline."""

    def __init__(self, fd: int):
        self.fd = fd
        os.set_blocking(fd, False)
        self.buffer = b""
        self.selector = selectors.DefaultSelector()
        self.selector.register(fd, selectors.EVENT_READ)

    def readline(self, timeout: float, on_eof) -> str:
        deadline = time.perf_counter() + timeout
        while b"\n" not in self.buffer:
            if len(self.buffer) > MAX_LINE:
                raise LinkFault("garbage", f"an answer of over {MAX_LINE} bytes with no end of line")
            left = deadline - time.perf_counter()
            if left <= 0 or not self.selector.select(left):
                raise LinkFault("stalled", f"no answer within {timeout * 1e3:.1f} ms")
            try:
                chunk = os.read(self.fd, 4096)
            except BlockingIOError:
                continue
            except OSError as exc:
                raise LinkFault("io", f"reading the link failed: {exc}") from None
            if not chunk:
                on_eof()
                raise LinkFault("died", "the link closed")
            self.buffer += chunk
        line, _, self.buffer = self.buffer.partition(b"\n")
        try:
            return line.decode("ascii").strip()
        except UnicodeDecodeError:
            raise LinkFault("garbage", f"answered bytes that are not text: {line[:60]!r}") from None

    def close(self) -> None:
        self.selector.close()


class ProcessLink:
    """A policy process: ``command`` (a list) started with pipes; `close` ends it (terminate, then kill)."""

    def __init__(self, command: list[str]):
        self.command = list(command)
        try:
            self.process = subprocess.Popen(self.command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                            stderr=subprocess.DEVNULL, bufsize=0, start_new_session=True)
        except OSError as exc:
            raise LinkFault("died", f"cannot start the policy process {self.command}: {exc}") from None
        self.reader = _LineReader(self.process.stdout.fileno())
        self.description = f"process {' '.join(self.command)} (pid {self.process.pid})"

    @property
    def pid(self) -> int:
        return self.process.pid

    def _died(self) -> None:
        try:
            code = self.process.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            raise LinkFault("died", "the policy process closed its output") from None
        how = f"was killed by signal {-code}" if code < 0 else f"exited with status {code}"
        raise LinkFault("died", f"the policy process {how}")

    def send(self, line: str) -> None:
        if self.process.poll() is not None:
            self._died()
        try:
            self.process.stdin.write((line + "\n").encode("ascii"))
        except (BrokenPipeError, OSError):
            self._died()

    def receive(self, timeout: float) -> str:
        return self.reader.readline(timeout, self._died)

    def close(self) -> None:
        self.reader.close()
        for stream in (self.process.stdin, self.process.stdout):
            try:
                stream.close()
            except OSError:
                pass
        if self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signal.SIGTERM)
                self.process.wait(timeout=1.0)
            except (subprocess.TimeoutExpired, ProcessLookupError, PermissionError):
                try:
                    os.killpg(self.process.pid, signal.SIGKILL)
                except (ProcessLookupError, PermissionError):
                    pass
                self.process.wait(timeout=5.0)


class SerialLink:
    """A serial device (``/dev/ttyACM0``, a pty's name) in raw mode at ``baud``: the board at its other end."""

    def __init__(self, path: str, baud: int = 115200):
        import termios
        import tty

        try:
            self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise LinkFault("io", f"cannot open the device {path}: {exc}") from None
        try:
            tty.setraw(self.fd)
            attrs = termios.tcgetattr(self.fd)
            speed = getattr(termios, f"B{int(baud)}", None)
            if speed is None:
                raise LinkFault("io", f"baud rate {baud} is not one termios knows")
            attrs[4] = attrs[5] = speed
            termios.tcsetattr(self.fd, termios.TCSANOW, attrs)
            termios.tcflush(self.fd, termios.TCIOFLUSH)
        except termios.error as exc:
            os.close(self.fd)
            raise LinkFault("io", f"{path} is not a serial device: {exc}") from None
        self.reader = _LineReader(self.fd)
        self.description = f"device {path} at {baud} baud"

    def _gone(self) -> None:
        raise LinkFault("died", "the device closed the line")

    def send(self, line: str) -> None:
        data = (line + "\n").encode("ascii")
        deadline = time.perf_counter() + 1.0
        while data:
            try:
                data = data[os.write(self.fd, data):]
            except BlockingIOError:
                if time.perf_counter() > deadline:
                    raise LinkFault("stalled", "the device accepts no more bytes") from None
                time.sleep(0.0005)
            except OSError as exc:
                raise LinkFault("died", f"writing to the device failed: {exc}") from None

    def receive(self, timeout: float) -> str:
        return self.reader.readline(timeout, self._gone)

    def close(self) -> None:
        self.reader.close()
        try:
            os.close(self.fd)
        except OSError:
            pass
