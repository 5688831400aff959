"""Feedback on long work, on a terminal only (issue 12, class 7).

* :func:`compile_notice`: one line when the compiled model kernel is not in numba's cache yet
  ("compiling the model kernel, first run only, ~15 s").  Cold means: no numba index file
  (``kernel.*.pyXY.nbi``) in the cache folder of the current numba cache key
  (:func:`dablib_fmi.model.kernel_cache_cold`), a directory listing, no compilation.
* :func:`run_bar`: a tqdm bar of simulated seconds for ``dablib-fmi dgen``.

Both write to stderr and only when it is a terminal, so pipes and logs stay clean.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TextIO

from .model import COLD_START_S, kernel_cache_cold

__all__ = ["kernel_cache_cold", "compile_notice", "run_bar", "NOTICE"]

NOTICE = f"dablib-fmi: compiling the model kernel, first run only, ~{COLD_START_S} s"


def _is_tty(stream) -> bool:
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except ValueError:  # a closed stream
        return False


def compile_notice(stream: TextIO | None = None) -> bool:
    """Print :data:`NOTICE` to ``stream`` (default stderr) if it is a terminal and the
    kernel cache is cold; returns whether it was printed."""
    stream = stream if stream is not None else sys.stderr
    if not _is_tty(stream) or not kernel_cache_cold():
        return False
    stream.write(NOTICE + "\n")
    stream.flush()
    return True


class _Bar:
    def __init__(self, bar) -> None:
        self.bar = bar

    def __call__(self, t_now: float, t_stop: float) -> None:
        step = float(t_now) - self.bar.n
        if step > 0:
            self.bar.update(step)

    def close(self) -> None:
        self.bar.close()


def run_bar(t_stop: float, desc: str, stream: TextIO | None = None
            ) -> Callable[[float, float], None] | None:
    """A progress callback ``(t_now, t_stop)`` drawing a tqdm bar of simulated seconds on
    ``stream`` (default stderr), or None if it is not a terminal.  Call ``.close()`` at the
    end (the bar is erased)."""
    stream = stream if stream is not None else sys.stderr
    if not _is_tty(stream) or not t_stop > 0:
        return None
    from tqdm import tqdm

    return _Bar(tqdm(total=float(t_stop), desc=desc, file=stream, leave=False, unit="s",
                     mininterval=0.2, dynamic_ncols=True,
                     bar_format="{desc}: {percentage:5.1f}%|{bar}| {n:.0f}/{total:.0f} s "
                                "simulated [{elapsed}<{remaining}]"))
