"""Speed of the fdlibm port (numba-compiled) against numba's ``math.*`` (system libm).

Run: ``python benchmarks/bench_fdlibm.py``.  Prints ns/call; no assertions.
"""

from __future__ import annotations

import math
import time

import numpy as np

from dablib_fmi.model import fdlibm
from dablib_fmi.model._jit import JIT, njit


def _make_loop(f):
    @njit(cache=False)
    def loop(xs: np.ndarray) -> float:
        acc = 0.0
        for i in range(xs.size):
            acc += f(xs[i])
        return acc

    return loop


def _ns_per_call(loop, xs: np.ndarray, repeat: int = 5) -> float:
    loop(xs[:10])  # compile
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        loop(xs)
        best = min(best, time.perf_counter() - t0)
    return best / xs.size * 1e9


def _libm_sin(x: float) -> float:
    return math.sin(x)


def _libm_exp(x: float) -> float:
    return math.exp(x)


def _libm_log(x: float) -> float:
    return math.log(x)


def _libm_asin(x: float) -> float:
    return math.asin(x)


def main(n: int = 1_000_000) -> None:
    """Print the ns/call table."""
    rng = np.random.default_rng(1)
    t = rng.uniform(84000.0, 90000.0, n)
    cases = [
        ("sin |x|<pi/4", rng.uniform(-0.78, 0.78, n), fdlibm.sin, _libm_sin),
        ("sin |x|<1e3", rng.uniform(-1e3, 1e3, n), fdlibm.sin, _libm_sin),
        ("sin x~2.7e7", 314.15926535897933 * t, fdlibm.sin, _libm_sin),
        ("exp [-700,700]", rng.uniform(-700.0, 700.0, n), fdlibm.exp, _libm_exp),
        ("log (0,1e6]", rng.uniform(1e-6, 1e6, n), fdlibm.log, _libm_log),
        ("asin [-1,1]", rng.uniform(-1.0, 1.0, n), fdlibm.asin, _libm_asin),
    ]
    if not JIT:
        print("numba disabled (DABLIB_FMI_JIT=0): timing the interpreter")
        n_small = 20_000
        cases = [(c[0], c[1][:n_small], c[2], c[3]) for c in cases]
    print(f"{'case':<16} {'fdlibm ns':>10} {'math.* ns':>10}")
    for name, xs, f, g in cases:
        a = _ns_per_call(_make_loop(f), xs)
        b = _ns_per_call(_make_loop(njit(cache=False)(g)), xs)
        print(f"{name:<16} {a:10.1f} {b:10.1f}")


if __name__ == "__main__":
    main()
