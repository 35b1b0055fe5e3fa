# Copyright 2026 IASBRR developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Command-line plumbing every IASBRR command shares.

One-line errors with exit code 2, progress on stderr, JSON on stdout.

Every command takes its input (a scenario, a bag, options), prints progress on stderr and, with
``--json``, exactly one JSON object on stdout.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
from typing import Any, Callable

__all__ = ["InputError", "run_main", "Progress", "Tally", "dump_json", "LIVE_PERIOD_S",
           "LOG_PERIOD_S"]


class InputError(ValueError):
    """Input a command cannot run with; the message says what is at fault."""


def run_main(main: Callable[[], int]) -> None:
    """
    Run a command; an `InputError` becomes one line on stderr and exit code 2.

    An `InputError` is a bad scenario, option or bag.
    """
    try:
        code = main()
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        code = 130
    sys.exit(code)


# Progress on stderr: on a terminal one live line, redrawn at most every LIVE_PERIOD_S; in a
# log file or CI (stderr not a terminal) one line every LOG_PERIOD_S of wall time (a dozen
# lines for a one-minute run), and the last one.
LIVE_PERIOD_S = 0.5
LOG_PERIOD_S = 5.0


class Progress:
    """
    Progress on stderr: ``sim time / duration, real-time factor``.

    A live line on a terminal, otherwise a line every `LOG_PERIOD_S` wall seconds and at the end.
    """

    def __init__(self, duration: float, dt: float, enabled: bool = True) -> None:
        self.duration, self.dt, self.enabled = duration, dt, enabled
        self.live = sys.stderr.isatty()
        self.period = LIVE_PERIOD_S if self.live else LOG_PERIOD_S
        self._last = -math.inf          # wall time of the last line

    def __call__(self, k: int, steps: int, wall: float) -> None:
        if not self.enabled or (k < steps and wall - self._last < self.period):
            return
        self._last = wall
        sim = k * self.dt
        rtf = sim / wall if wall > 0 else float("inf")
        line = f"t = {sim:7.2f} / {self.duration:.2f} s   real-time factor {rtf:7.1f}x"
        if self.live:
            print("\r" + line, end="" if k < steps else "\n", file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)


class Tally:
    """
    Progress of a batch of independent runs on stderr: ``runs done / submitted``.

    The conventions of `Progress` (a live line on a terminal, otherwise a line every
    `LOG_PERIOD_S` and at `close`); `say` prints a message line above the live line. Safe to
    call from several threads.
    """

    def __init__(self, label: str = "runs", enabled: bool = True) -> None:
        self.label, self.enabled = label, enabled
        self.total = self.done = self.cached = 0
        self.live = sys.stderr.isatty()
        self.period = LIVE_PERIOD_S if self.live else LOG_PERIOD_S
        self._start = time.monotonic()
        self._last = -math.inf
        self._lock = threading.Lock()

    def add(self, n: int) -> None:
        """Count ``n`` more runs submitted."""
        with self._lock:
            self.total += n

    def tick(self, cached: bool = False) -> None:
        """Count one run done (``cached``: its result came from a cache)."""
        with self._lock:
            self.done += 1
            self.cached += cached
            if time.monotonic() - self._last >= self.period:
                self._draw()

    def say(self, msg: str) -> None:
        """Print one message line (above the live line on a terminal)."""
        if not self.enabled:
            return
        with self._lock:
            if self.live:
                print("\r\033[K" + msg, file=sys.stderr, flush=True)
                self._draw()
            else:
                print(msg, file=sys.stderr, flush=True)

    def close(self) -> None:
        """Print the final count (and end the live line)."""
        with self._lock:
            if self.total:
                self._draw()
            if self.enabled and self.live and self.total:
                print(file=sys.stderr, flush=True)

    def line(self) -> str:
        """Return the progress text: done / submitted, cached, elapsed, estimated time left."""
        wall = time.monotonic() - self._start
        text = f"{self.label}: {self.done}/{self.total} done"
        if self.cached:
            text += f" ({self.cached} from the cache)"
        text += f", {wall:.0f} s"
        computed = self.done - self.cached
        if computed and self.done < self.total:
            text += f", about {wall / computed * (self.total - self.done):.0f} s left"
        return text

    def _draw(self) -> None:
        if not self.enabled:
            return
        self._last = time.monotonic()
        if self.live:
            print("\r\033[K" + self.line(), end="", file=sys.stderr, flush=True)
        else:
            print(self.line(), file=sys.stderr, flush=True)


def dump_json(obj: dict[str, Any]) -> str:
    """JSON with infinities as null (JSON has none)."""
    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list):
            return [clean(x) for x in v]
        return v
    return json.dumps(clean(obj), indent=2)
