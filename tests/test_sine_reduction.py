"""``fdlibm.sin_cw`` (Cody-Waite reduction, 50 Hz sine) against fdlibm's ``sin``, bit for bit.

The kernel uses ``sin_cw`` for the ADist sine only at stage times of the default grid
(h = 0.0025 s, t <= 86 400 s; noise.mains_sine).  These tests compare it with the fdlibm
path on exactly those arguments, formed as kernel.py forms them:

* tk = k*h (the major step; t_next = (k+1)*h is the next tk),
* ode4: tm = tk + 0.5*h,
* ode5: tk + h*_C5[st], st = 1..4.

The exhaustive run (every argument of the k_rem_pio2 range, t 5242.88-86 400 s, ~45 s) is
marked ``slow`` and runs in CI with the rest (deselect it with ``-m 'not slow'``); beside it
every 61st step (3.2 million arguments) plus random and near-m*pi/8 arguments of the fast range
are checked.
The argument counts are those of the measured note (shared/notes/sine-reduction.md):
64,925,695 for ode4, 162,314,237 for ode5.
"""

from __future__ import annotations

import math
import os
import struct
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from dablib_fmi.model import fdlibm
from dablib_fmi.model._jit import JIT, f2i, i2f
from dablib_fmi.model.kernel import _C5
from dablib_fmi.model.noise import GRID_STEP, GRID_T_MAX, SINE_OMEGA, mains_sine

if not JIT:  # pragma: no cover - the loops need numba
    pytest.skip("numba absent or DABLIB_FMI_JIT=0", allow_module_level=True)

import numba  # noqa: E402

#: high words bounding the fast range (exclusive): 2**20*pi/2 ~ 1.647e6 < x < 2**25
HI_LO, HI_HI = 0x413921FB, 0x41800000
#: last step index of the verified grid, 86 400 s / 0.0025 s
K_MAX = 34_560_000
#: first step whose major time lies in the fast range (x = 100*pi*k*h > 0x413921FC00000000)
K_FIRST = 2_097_153


@numba.njit(cache=False)
def _grid(k0: int, k1: int, stride: int, h: float, omega: float, c5: np.ndarray,
          t_max: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Counts and mismatches per stage class (tk, tm, c5[1..4]) over k = k0..k1 by stride."""
    cnt = np.zeros(6, np.int64)
    bad = np.zeros(6, np.int64)
    first = -1
    for k in range(k0, k1 + 1, stride):
        tk = k * h
        for st in range(6):
            if st == 0:
                t = tk
            elif st == 1:
                t = tk + 0.5 * h
            else:
                t = tk + h * c5[st - 1]
            if t > t_max:
                continue
            x = omega * t
            hx = f2i(x) >> 32
            if hx <= 0x413921FB or hx >= 0x41800000:
                continue
            cnt[st] += 1
            if f2i(fdlibm.sin_cw(x)) != f2i(fdlibm.sin(x)):
                bad[st] += 1
                if first < 0:
                    first = k
    return cnt, bad, first


@numba.njit(cache=False)
def _mismatches(xs: np.ndarray) -> int:
    """Number of arguments where sin_cw and sin differ in any bit."""
    bad = 0
    for x in xs:
        if f2i(fdlibm.sin_cw(x)) != f2i(fdlibm.sin(x)):
            bad += 1
    return bad


def _run_grid(stride: int) -> tuple[np.ndarray, np.ndarray, int]:
    return _grid(0, K_MAX, stride, GRID_STEP, SINE_OMEGA, _C5, GRID_T_MAX)


def test_grid_constants() -> None:
    """The grid the kernel's fast path assumes: the spec's 0.0025 s default and 86 400 s."""
    assert GRID_STEP == 0.0025 and GRID_T_MAX == 86400.0
    assert K_MAX * GRID_STEP == GRID_T_MAX
    assert list(_C5[1:5]) == [0.2, 0.3, 0.8, 8.0 / 9.0]
    # the fast range starts between steps K_FIRST-1 and K_FIRST
    assert f2i(SINE_OMEGA * ((K_FIRST - 1) * GRID_STEP)) >> 32 == HI_LO
    assert f2i(SINE_OMEGA * (K_FIRST * GRID_STEP)) >> 32 == HI_LO + 1


def test_grid_strided() -> None:
    """Every 61st step of the default grid, all six stage classes: >= 3 million arguments
    (the quick loop's share of the exhaustive run below, which the full run adds)."""
    cnt, bad, first = _run_grid(61)
    assert cnt.sum() >= 3_000_000
    assert bad.sum() == 0, (bad, first)


@pytest.mark.slow
def test_grid_exhaustive() -> None:
    """Every k_rem_pio2-range stage argument of ode4 and ode5 up to 86 400 s (~1 min)."""
    cnt, bad, first = _run_grid(1)
    assert cnt[0] + cnt[1] == 64_925_695  # ode4: tk, tm (t_next is the next tk)
    assert cnt[0] + cnt[2:].sum() == 162_314_237  # ode5: tk and the four inner stages
    assert bad.sum() == 0, (bad, first)


def test_random_fast_range() -> None:
    """2 million random doubles uniform in bit pattern over the fast range: all equal."""
    rng = np.random.default_rng(20261217)
    lo, hi = (HI_LO + 1) << 32, HI_HI << 32
    xs = rng.integers(lo, hi, size=2_000_000, dtype=np.int64).view(np.float64)
    assert xs.min() > 2**20 * math.pi / 2 and xs.max() < 2.0**25
    assert _mismatches(xs) == 0


def test_near_multiples_of_pi_over_8() -> None:
    """Arguments within 4 ulp of m*pi/8 over the fast range (n and octant boundaries)."""
    m = np.arange(4_194_305, 85_445_000, 61, dtype=np.int64)  # m*pi/8 in the fast range
    base = (m.astype(np.float64) * (math.pi / 8.0)).view(np.int64)
    xs = (base[:, None] + np.arange(-4, 5, dtype=np.int64)[None, :]).ravel().view(np.float64)
    hx = xs.view(np.int64) >> 32
    xs = xs[(hx > HI_LO) & (hx < HI_HI)]
    assert xs.size > 10_000_000
    assert _mismatches(xs) == 0


def test_outside_range_is_fdlibm() -> None:
    """Arguments outside the fast range take fdlibm's path unchanged (bits of sin)."""
    edge = i2f(HI_LO << 32 | 0xFFFFFFFF), i2f(HI_HI << 32)
    xs = [0.0, -0.0, 1.0, 5000.0, 1.6e6, edge[0], edge[1], 3.4e7, 1e300, -2.0e6, -edge[1],
          math.inf, -math.inf]
    for x in xs:
        assert f2i(fdlibm.sin_cw(x)) == f2i(fdlibm.sin(x)), x
    assert math.isnan(fdlibm.sin_cw(math.nan))


def test_mains_sine_dispatch() -> None:
    """mains_sine(t, grid) equals the fdlibm sine on grid times on both sides of 86 400 s."""
    for k in (K_FIRST - 1, K_FIRST, 20_000_000, K_MAX, K_MAX + 1, 40_000_000):
        t = k * GRID_STEP
        want = 0.0025 * fdlibm.sin(SINE_OMEGA * t)
        assert f2i(mains_sine(t, True)) == f2i(want) == f2i(mains_sine(t, False)), k


_INTERPRETED = """
import sys
from dablib_fmi.model import fdlibm
from dablib_fmi.model._jit import JIT
assert not JIT and not hasattr(fdlibm.sin_cw, "signatures")
for line in sys.stdin:
    print(fdlibm.sin_cw(float.fromhex(line)).hex())
"""


def test_interpreted_path() -> None:
    """sin_cw in plain Python (DABLIB_FMI_JIT=0) equals the compiled fdlibm sin on 6,000
    grid arguments of every stage class and 2,000 random ones."""
    ks = np.linspace(K_FIRST, K_MAX - 1, 1000).astype(np.int64)
    h = GRID_STEP
    ts = [t for k in ks for t in (k * h, k * h + 0.5 * h, *(k * h + h * c for c in _C5[1:5]))]
    rng = np.random.default_rng(7)
    rand = rng.integers((HI_LO + 1) << 32, HI_HI << 32, size=2000, dtype=np.int64)
    xs = [SINE_OMEGA * t for t in ts] + list(rand.view(np.float64))
    env = dict(os.environ, DABLIB_FMI_JIT="0")
    root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [root, env.get("PYTHONPATH")]))
    out = subprocess.run([sys.executable, "-c", _INTERPRETED], env=env, text=True,
                         input="".join(float(x).hex() + "\n" for x in xs),
                         capture_output=True, check=False)
    assert out.returncode == 0, out.stderr
    got = [float.fromhex(v) for v in out.stdout.split()]
    assert len(got) == len(xs) == 8000
    bad = [x for x, g in zip(xs, got) if f2i(g) != f2i(fdlibm.sin(x))]
    assert bad == []


def _bits_double(u: int) -> float:
    return struct.unpack("<d", struct.pack("<Q", u))[0]


def test_cody_waite_pieces() -> None:
    """P1..P4 + T5 is pi/2 to 2**-160, and fn*Pi is exact for fn < 2**25 (<= 53 bits)."""
    from test_fdlibm import _pi

    f = fdlibm
    pieces = (f._CW_P1, f._CW_P2, f._CW_P3, f._CW_P4)
    assert [struct.unpack("<Q", struct.pack("<d", p))[0] for p in (*pieces, f._CW_T5)] == [
        0x3FF921FB54000000, 0x3E110B4600000000, 0x3C91A62630000000, 0x3AE8A2E036000000,
        0x39207344A4093822,
    ]  # fmt: skip
    rest = _pi() / 2 - sum(Fraction(p) for p in pieces)
    assert f._CW_T5 == float(rest)
    assert abs(rest - Fraction(f._CW_T5)) < Fraction(1, 2**160)
    for p in pieces:
        m, _ = math.frexp(p)
        assert (Fraction(m) * 2**28).denominator == 1  # <= 28 significant bits
    assert f._PIO4_LO == float(_pi() / 4 - Fraction(f._PIO4_HI))
    assert _bits_double(0x3FF921FB40000000) == f.PIO2_TABLE[0]
