"""Terminal progress display for long data-set generation: per run and overall, with ETA.

Drawn with tqdm, and only when the stream is a terminal (``stream.isatty()``); otherwise every
method is a no-op, so redirected output and CI logs stay clean.  Times are wall-clock seconds,
amounts are simulated seconds.
"""

from __future__ import annotations

import sys
import threading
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


_RUN_FORMAT = "  {desc:<28} {percentage:5.1f}% {n:8.0f}/{total:.0f} s  ETA {remaining}"
_ALL_FORMAT = ("overall {percentage:5.1f}%|{bar:20}| {desc}  {n:.0f}/{total:.0f} s simulated"
               "  elapsed {elapsed}  ETA {remaining}")


class Progress:
    """Live status lines (tqdm): one per active run and one overall line with the ETA.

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
        self._lock = threading.Lock()
        self._runs: dict[str, object] = {}  # run_id -> its tqdm bar
        self._seen: dict[str, float] = {}  # run_id -> simulated seconds counted so far
        self._overall = None
        if self.enabled:
            from tqdm import tqdm

            self._tqdm = tqdm
            self._overall = tqdm(total=self.total, file=self.stream, position=0, leave=False,
                                 bar_format=_ALL_FORMAT, mininterval=0.2, dynamic_ncols=True)
            self._overall.set_description_str(f"0/{n_runs} runs", refresh=False)

    def _position(self) -> int:
        used = {getattr(b, "pos", 0) for b in self._runs.values()}
        used = {abs(p) for p in used}
        return next(i for i in range(1, len(self._runs) + 2) if i not in used)

    def _advance(self, run_id: str, t_now: float) -> None:
        delta = t_now - self._seen.get(run_id, 0.0)
        self._seen[run_id] = t_now
        if delta > 0:
            self._overall.update(delta)

    # ---- events ----
    def update(self, run_id: str, t_now: float, t_stop: float) -> None:
        """Run ``run_id`` has simulated ``t_now`` of ``t_stop`` seconds."""
        if not self.enabled:
            return
        with self._lock:
            bar = self._runs.get(run_id)
            new = bar is None
            if new:
                bar = self._tqdm(total=max(float(t_stop), 1e-9), desc=run_id,
                                 file=self.stream, position=self._position(), leave=False,
                                 bar_format=_RUN_FORMAT, mininterval=0.2, dynamic_ncols=True)
                self._runs[run_id] = bar
            step = float(t_now) - bar.n
            if step > 0:
                bar.update(step)
            self._advance(run_id, float(t_now))
            if new:  # a new line: draw it now (tqdm draws at most every 0.2 s otherwise)
                bar.refresh()
                self._overall.refresh()

    def finish(self, run_id: str, t_stop: float) -> None:
        """Run ``run_id`` is complete (its ``t_stop`` simulated seconds count as done)."""
        self.done_runs += 1
        self.done_sim += float(t_stop)
        if not self.enabled:
            return
        with self._lock:
            bar = self._runs.pop(run_id, None)
            if bar is not None:
                bar.close()
            self._advance(run_id, float(t_stop))
            self._overall.set_description_str(f"{self.done_runs}/{self.n_runs} runs",
                                              refresh=False)
            self._overall.refresh()

    def close(self) -> None:
        """Erase the status lines."""
        if not self.enabled:
            return
        with self._lock:
            for bar in self._runs.values():
                bar.close()
            self._runs.clear()
            self._overall.close()
            self.stream.flush()
