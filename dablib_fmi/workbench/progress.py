"""Terminal progress display for long data-set generation: per run and overall, with ETA.

The display is drawn only when the stream is a terminal (``stream.isatty()``); otherwise every
method is a no-op, so redirected output and CI logs stay clean.  Times are wall-clock seconds,
amounts are simulated seconds.
"""

from __future__ import annotations

import shutil
import sys
import threading
import time
from typing import TextIO

__all__ = ["Progress", "format_duration"]


def format_duration(seconds: float) -> str:
    """``75.2`` -> ``'1:15'``, ``3725`` -> ``'1:02:05'`` (wall-clock seconds)."""
    if seconds != seconds or seconds < 0 or seconds == float("inf"):
        return "--:--"
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Progress:
    """Live status lines: one per active run and one overall line with the ETA.

    Parameters
    ----------
    total : float
        Simulated seconds to generate in this invocation (skipped runs excluded) [s].
    n_runs : int
        Number of runs to generate.
    stream : text stream, optional
        Where to draw (default ``sys.stderr``); nothing is drawn unless it is a TTY.
    enabled : bool, optional
        Force on/off; default: ``stream.isatty()``.
    """

    def __init__(self, total: float, n_runs: int, stream: TextIO | None = None,
                 enabled: bool | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self.total = max(float(total), 1e-9)
        self.n_runs = n_runs
        self.done_runs = 0
        self.done_sim = 0.0
        self.active: dict[str, tuple[float, float, float]] = {}  # id -> (t_now, t_stop, start)
        self.t0 = time.monotonic()
        self._lines = 0
        self._last_draw = 0.0
        self._lock = threading.Lock()

    # ---- events ----
    def update(self, run_id: str, t_now: float, t_stop: float) -> None:
        """Run ``run_id`` has simulated ``t_now`` of ``t_stop`` seconds."""
        if not self.enabled:
            return
        with self._lock:
            start = self.active.get(run_id, (0.0, 0.0, time.monotonic()))[2]
            self.active[run_id] = (float(t_now), float(t_stop), start)
            self._draw()

    def finish(self, run_id: str, t_stop: float) -> None:
        """Run ``run_id`` is complete (its ``t_stop`` simulated seconds count as done)."""
        self.done_runs += 1
        self.done_sim += float(t_stop)
        if not self.enabled:
            return
        with self._lock:
            self.active.pop(run_id, None)
            self._draw(force=True)

    def close(self) -> None:
        """Erase the status lines."""
        if not self.enabled:
            return
        with self._lock:
            self._erase()
            self.stream.flush()

    # ---- drawing ----
    def _erase(self) -> None:
        if self._lines:
            self.stream.write(f"\x1b[{self._lines}F\x1b[J")
            self._lines = 0

    def _draw(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_draw < 0.2:
            return
        self._last_draw = now
        width = max(40, shutil.get_terminal_size((100, 20)).columns - 1)
        elapsed = now - self.t0
        sim = self.done_sim + sum(t for t, _, _ in self.active.values())
        frac = min(sim / self.total, 1.0)
        rate = sim / elapsed if elapsed > 0 else 0.0
        eta = (self.total - sim) / rate if rate > 0 else float("nan")
        lines = []
        for run_id, (t_now, t_stop, start) in sorted(self.active.items()):
            r_rate = t_now / (now - start) if now > start and t_now > 0 else 0.0
            r_eta = (t_stop - t_now) / r_rate if r_rate > 0 else float("nan")
            pct = 100.0 * t_now / t_stop if t_stop > 0 else 100.0
            lines.append(f"  {run_id:<28} {pct:5.1f}%  {t_now:8.0f}/{t_stop:.0f} s  "
                         f"ETA {format_duration(r_eta)}")
        bar_w = 20
        fill = int(round(frac * bar_w))
        lines.append(f"overall [{'#' * fill}{'.' * (bar_w - fill)}] {100 * frac:5.1f}%  "
                     f"{self.done_runs}/{self.n_runs} runs  {sim:.0f}/{self.total:.0f} s "
                     f"simulated  elapsed {format_duration(elapsed)}  "
                     f"ETA {format_duration(eta)}")
        self._erase()
        self.stream.write("".join(line[:width] + "\n" for line in lines))
        self.stream.flush()
        self._lines = len(lines)
