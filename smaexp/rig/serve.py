"""Serving a :class:`~smaexp.rig.fake.FakeRig` on a pseudo-terminal (``smaexp fake-rig``).

The server opens a pty (``os.openpty``), puts its terminal side in raw mode (no echo, no line
editing: a rig's serial port has neither) and keeps that side open itself, so that hosts can
open and close ``port`` (``/dev/pts/N``) one run after another while the rig lives on. Closing
the master side (a ``disconnect`` fault, or the process ending) is what the host sees as a
pulled cable: its next read or write fails.

The pty carries bytes as fast as the kernel moves them; a real 115200 baud link adds about
87 us per byte (about 5 ms for a command and its sample).
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty

from .fake import FakeRig


class PtyServer:
    """One fake rig on one pty; :meth:`serve` runs until stopped or disconnected."""

    def __init__(self, rig: FakeRig, *, poll_s: float = 0.005):
        self.rig = rig
        self.poll_s = poll_s
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        os.set_blocking(self.master, False)
        self._buf = bytearray()
        self._closed = False
        self.dropped_bytes = 0

    def serve(self, stop: threading.Event | None = None) -> str:
        """Serve until ``stop`` is set (returns ``"stopped"``) or a ``disconnect`` fault
        (``"disconnect"``); the pty is closed either way."""
        rig = self.rig
        try:
            while stop is None or not stop.is_set():
                now = time.monotonic()
                if rig.disconnect_due(now):
                    rig.disconnect(now)
                    return "disconnect"
                if rig.stalled(now):
                    time.sleep(self.poll_s)
                    rig.poll()  # hung: what it would say is lost, its watchdog still acts
                    continue
                ready, _, _ = select.select([self.master], [], [], self.poll_s)
                if ready:
                    self._read()
                self._send(rig.poll())
            return "stopped"
        finally:
            self.close()

    def _read(self) -> None:
        try:
            data = os.read(self.master, 4096)
        except (BlockingIOError, InterruptedError):
            return
        self._buf += data
        while True:
            i = self._buf.find(b"\n")
            if i < 0:
                if len(self._buf) > 4096:  # a stream of garbage without newlines
                    self._send(self.rig.receive(bytes(self._buf)))
                    self._buf.clear()
                return
            line = bytes(self._buf[:i + 1])
            del self._buf[:i + 1]
            if self.rig.stalled():
                self._buf[:0] = line  # a stall began mid-buffer: the rest waits, unread
                return
            replies = self.rig.receive(line)
            delay = self.rig.reply_delay_s()
            if delay and replies:
                time.sleep(delay)
            self._send(replies)

    def _send(self, lines: list[bytes]) -> None:
        for line in lines:
            try:
                os.write(self.master, line)
            except BlockingIOError:  # nobody reads the port and its buffer is full
                self.dropped_bytes += len(line)
            except OSError:
                return

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            for fd in (self.master, self._slave):
                try:
                    os.close(fd)
                except OSError:
                    pass


def serve_in_thread(rig: FakeRig) -> tuple[PtyServer, threading.Thread, threading.Event]:
    """Start a server in a daemon thread (for tests); set the event to stop it."""
    server = PtyServer(rig)
    stop = threading.Event()
    thread = threading.Thread(target=server.serve, args=(stop,), daemon=True, name="fake-rig")
    thread.start()
    return server, thread, stop
