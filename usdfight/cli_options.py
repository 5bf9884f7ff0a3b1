"""Options several ``usdfight`` verbs share, defined once (as OpenUSD's
``usdAppUtils/framesArgs.py`` does for its tools), and the progress display of the verbs.

``--frames START:END`` is parsed here into a ``(first, last)`` pair of time codes, so a bad
range is a one-line usage error before anything is read.
"""

from __future__ import annotations

import argparse
import sys

from usdfight.frames import parse_frames


def add_frames(parser: argparse.ArgumentParser, help: str) -> None:
    """``--frames START:END``: inclusive time codes, as ``(first, last)`` floats."""
    parser.add_argument("--frames", metavar="START:END", type=parse_frames, help=help)


def add_seed(parser: argparse.ArgumentParser,
             help: str = "seed of every random choice (default: the shot's)",
             default: int | None = None) -> None:
    """``--seed N``."""
    parser.add_argument("--seed", type=int, default=default, help=help)


def add_json(parser: argparse.ArgumentParser, help: str) -> None:
    """``--json``: machine-readable output on stdout."""
    parser.add_argument("--json", action="store_true", help=help)


def add_quiet(parser: argparse.ArgumentParser, help: str = "no progress on stderr") -> None:
    """``--quiet``: nothing on stderr but errors."""
    parser.add_argument("--quiet", action="store_true", help=help)


class ProgressLines:
    """Shows a verb's :class:`usdfight.api.Progress` on stderr, unless quiet: each message
    as a ``verb: message`` line, and counts as a bar on a terminal, else as a line now and
    then. ``unit`` says what the counts are: ``"frames"`` of a solve (shown as seconds
    animated, a line per second), ``"images"`` rendered (a line per tenth) or ``"share"``
    analysed (a line per step). ``windows_to`` prints each crowd window's JSON line there
    (``--json-progress``), quiet or not."""

    def __init__(self, verb: str, quiet: bool = False, unit: str = "frames",
                 windows_to=None) -> None:
        self.verb, self.quiet, self.unit, self.windows_to = verb, quiet, unit, windows_to
        self._shown = 0
        self._step = ""

    def say(self, line: str) -> None:
        """One ``verb: line`` on stderr unless quiet."""
        if not self.quiet:
            print(f"{self.verb}: {line}", file=sys.stderr, flush=True)

    def __call__(self, event) -> None:
        if event.window is not None and self.windows_to is not None:
            print(event.window.as_json(), file=self.windows_to, flush=True)
        if self.quiet:
            return
        if event.total:
            {"frames": self._frames, "images": self._images, "share": self._share}[self.unit](
                event)
        elif event.message:
            self.say(event.message)

    def _bar(self, done: float, total: float, text: str) -> None:
        width = 30
        filled = int(width * min(done, total) / max(total, 1))
        print(f"\r{self.verb} [{'#' * filled}{'.' * (width - filled)}] {text}",
              end="" if done < total else "\n", file=sys.stderr, flush=True)

    def _frames(self, event) -> None:
        fps, frame_count = event.fps or 1.0, event.total
        total_seconds = (frame_count - 1) / fps if frame_count > 1 else 0.0
        seconds = min(event.done, frame_count) / fps
        if sys.stderr.isatty():
            self._bar(event.done, frame_count, f"{seconds:5.1f} of {total_seconds:.1f} s")
            return
        while self._shown + 1 <= seconds:
            self._shown += 1
            self.say(f"{self._shown} s of {total_seconds:.1f} s animated")

    def _images(self, event) -> None:
        done, total = int(event.done), int(event.total)
        if sys.stderr.isatty():
            self._bar(done, total, f"{done}/{total} frames")
            return
        tenth = min(10, done * 10 // max(total, 1))
        if tenth > self._shown:
            self._shown = tenth
            self.say(f"{done}/{total} frames")

    def _share(self, event) -> None:
        if event.message != self._step:
            self._step = event.message
            filled = round(event.done * 20)
            self.say(f"[{'#' * filled}{'.' * (20 - filled)}] {event.done:4.0%} {event.message}")
