"""Bit-exactness of ``dablib_fmi.model.fdlibm`` against java.lang.StrictMath (= fdlibm 5.3).

Reference vectors: ``tests/data/fdlibm_vectors.csv``, made by
``tests/data/gen_fdlibm_vectors.java`` (see its header).  The constants are in
addition checked against fdlibm's decimal literals and, where they are
derived from pi or ln 2, against those numbers computed here with integers.
"""

from __future__ import annotations

import csv
import importlib.util
import math
import os
import struct
import subprocess
import sys
from fractions import Fraction
from functools import lru_cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if importlib.util.find_spec("dablib_fmi") is None:  # pragma: no cover - run outside the root
    sys.path.insert(0, str(ROOT))

from dablib_fmi.model import fdlibm  # noqa: E402
from dablib_fmi.model._jit import JIT  # noqa: E402

VECTORS = ROOT / "tests" / "data" / "fdlibm_vectors.csv"
FUNCS = ("sin", "cos", "asin", "exp", "log")


def _bits(x: float) -> int:
    return struct.unpack("<q", struct.pack("<d", x))[0]


def _double(h: str) -> float:
    return struct.unpack("<d", struct.pack("<Q", int(h, 16)))[0]


@lru_cache(maxsize=1)
def _rows() -> list[tuple[str, str, str]]:
    with VECTORS.open(newline="") as fh:
        return [(r["func"], r["x_hex"], r["y_hex"]) for r in csv.DictReader(fh)]


def _mismatches(func: str) -> list[str]:
    f = getattr(fdlibm, func)
    bad = []
    for name, xh, yh in _rows():
        if name != func:
            continue
        x, want = _double(xh), _double(yh)
        got = f(x)
        if math.isnan(want) and math.isnan(got):
            continue
        if _bits(got) != _bits(want):
            bad.append(f"{func}({x!r}) [{xh}] = {got!r}, want {want!r} [{yh}]")
    return bad


def test_vector_counts() -> None:
    counts = {f: 0 for f in FUNCS}
    for name, _, _ in _rows():
        counts[name] += 1
    assert all(n >= 1900 for n in counts.values()), counts


@pytest.mark.parametrize("func", FUNCS)
def test_bit_exact(func: str) -> None:
    """Every vector, through the compiled path (interpreted if numba is off)."""
    bad = _mismatches(func)
    assert not bad, f"{len(bad)} mismatches, first: " + "\n".join(bad[:10])


def test_compiled() -> None:
    """The functions above really were the numba-compiled ones."""
    if not JIT:
        pytest.skip("numba absent or DABLIB_FMI_JIT=0")
    assert all(getattr(fdlibm, f).signatures for f in FUNCS)


_INTERPRETED = """
import sys
from dablib_fmi.model import fdlibm
from dablib_fmi.model._jit import JIT
assert not JIT and not hasattr(fdlibm.sin, "signatures")
sys.path.insert(0, sys.argv[1])
import test_fdlibm as t
bad = [m for f in t.FUNCS for m in t._mismatches(f)]
print(len(t._rows()), len(bad))
print("\\n".join(bad[:10]))
"""


def test_bit_exact_interpreted() -> None:
    """Every vector again, with numba disabled (plain Python), in a subprocess."""
    env = dict(os.environ, DABLIB_FMI_JIT="0")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    out = subprocess.run(
        [sys.executable, "-c", _INTERPRETED, str(Path(__file__).parent)],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    n, nbad = map(int, out.stdout.split("\n", 1)[0].split())
    assert n == len(_rows())
    assert nbad == 0, out.stdout


def test_rem_pio2_paths() -> None:
    """Argument reduction: n = N (mod 8) and y0 + y1 = x - N*pi/2, N the nearest integer."""
    pi = _pi()
    for x in (2.0, -4.0, 100.0, 823550.0, 3e7, 314.15926535897933 * 85500.0025, 1e22, 1e300,
              -5e15):  # fmt: skip
        n, y0, y1 = fdlibm.rem_pio2(x)
        big_n = round(Fraction(x) * 2 / pi)
        assert (big_n - n) % 8 == 0
        exact = Fraction(x) - big_n * pi / 2
        assert abs(exact - Fraction(y0) - Fraction(y1)) < Fraction(1, 2**75)
        assert y0 == y0 + y1


# ---------------------------------------------------------------- constants

# fdlibm 5.3's decimal literals (the hex words are what the module uses)
DECIMALS = [
    ("_TWO24", "1.67772160000000000000e+07"),
    ("_TWON24", "5.96046447753906250000e-08"),
    ("_S1", "-1.66666666666666324348e-01"),
    ("_S2", "8.33333333332248946124e-03"),
    ("_S3", "-1.98412698298579493134e-04"),
    ("_S4", "2.75573137070700676789e-06"),
    ("_S5", "-2.50507602534068634195e-08"),
    ("_S6", "1.58969099521155010221e-10"),
    ("_C1", "4.16666666666666019037e-02"),
    ("_C2", "-1.38888888888741095749e-03"),
    ("_C3", "2.48015872894767294178e-05"),
    ("_C4", "-2.75573143513906633035e-07"),
    ("_C5", "2.08757232129817482790e-09"),
    ("_C6", "-1.13596475577881948265e-11"),
    ("_INVPIO2", "6.36619772367581382433e-01"),
    ("_PIO2_1", "1.57079632673412561417e+00"),
    ("_PIO2_1T", "6.07710050650619224932e-11"),
    ("_PIO2_2", "6.07710050630396597660e-11"),
    ("_PIO2_2T", "2.02226624879595063154e-21"),
    ("_PIO2_3", "2.02226624871116645580e-21"),
    ("_PIO2_3T", "8.47842766036889956997e-32"),
    ("_PIO2_HI", "1.57079632679489655800e+00"),
    ("_PIO2_LO", "6.12323399573676603587e-17"),
    ("_PIO4_HI", "7.85398163397448278999e-01"),
    ("_PS0", "1.66666666666666657415e-01"),
    ("_PS1", "-3.25565818622400915405e-01"),
    ("_PS2", "2.01212532134862925881e-01"),
    ("_PS3", "-4.00555345006794114027e-02"),
    ("_PS4", "7.91534994289814532176e-04"),
    ("_PS5", "3.47933107596021167570e-05"),
    ("_QS1", "-2.40339491173441421878e+00"),
    ("_QS2", "2.02094576023350569471e+00"),
    ("_QS3", "-6.88283971605453293030e-01"),
    ("_QS4", "7.70381505559019352791e-02"),
    ("_TWOM1000", "9.33263618503218878990e-302"),
    ("_O_THRESHOLD", "7.09782712893383973096e+02"),
    ("_U_THRESHOLD", "-7.45133219101941108420e+02"),
    ("_LN2HI", "6.93147180369123816490e-01"),
    ("_LN2LO", "1.90821492927058770002e-10"),
    ("_INVLN2", "1.44269504088896338700e+00"),
    ("_P1", "1.66666666666666019037e-01"),
    ("_P2", "-2.77777777770155933842e-03"),
    ("_P3", "6.61375632143793436117e-05"),
    ("_P4", "-1.65339022054652515390e-06"),
    ("_P5", "4.13813679705723846039e-08"),
    ("_TWO54", "1.80143985094819840000e+16"),
    ("_LG1", "6.666666666666735130e-01"),
    ("_LG2", "3.999999999940941908e-01"),
    ("_LG3", "2.857142874366239149e-01"),
    ("_LG4", "2.222219843214978396e-01"),
    ("_LG5", "1.818357216161805012e-01"),
    ("_LG6", "1.531383769920937332e-01"),
    ("_LG7", "1.479819860511658591e-01"),
]
PIO2_DECIMALS = [
    "1.57079625129699707031e+00",
    "7.54978941586159635335e-08",
    "5.39030252995776476554e-15",
    "3.28200341580791294123e-22",
    "1.27065575308067607349e-29",
    "1.22933308981111328932e-36",
    "2.73370053816464559624e-44",
    "2.16741683877804819444e-51",
]


@pytest.mark.parametrize(("name", "dec"), DECIMALS)
def test_constant_decimal(name: str, dec: str) -> None:
    assert getattr(fdlibm, name) == float(dec)


_NBITS = 2400


def _atan_inv(k: int) -> int:
    """atan(1/k) * 2**(_NBITS+16), by its Taylor series in integers."""
    one = 1 << (_NBITS + 16)
    term = one // k
    s, n, sign = term, 1, -1
    while term:
        term //= k * k
        n += 2
        s += sign * (term // n)
        sign = -sign
    return s


@lru_cache(maxsize=1)
def _pi() -> Fraction:
    """pi to ~2400 bits (Machin)."""
    return Fraction(16 * _atan_inv(5) - 4 * _atan_inv(239), 1 << (_NBITS + 16))


def _ln2() -> Fraction:
    """ln 2 = 2 atanh(1/3) to ~2400 bits."""
    one = 1 << (_NBITS + 16)
    term = one // 3
    s, n = term, 1
    while term:
        term //= 9
        n += 2
        s += term // n
    return Fraction(2 * s, 1 << (_NBITS + 16))


def test_two_over_pi_table() -> None:
    v = math.floor(2 / _pi() * (1 << (24 * 66)))
    want = [(v >> (24 * (65 - i))) & 0xFFFFFF for i in range(66)]
    assert list(fdlibm.TWO_OVER_PI) == want


def test_pio2_table() -> None:
    p2 = _pi() / 2
    for k, dec in enumerate(PIO2_DECIMALS):
        e = 24 * (k + 1) - 1
        want = Fraction(math.floor(p2 * 2**e) % (1 << 24), 2**e)
        assert fdlibm.PIO2_TABLE[k] == float(want) == float(dec)


def test_npio2_hw_table() -> None:
    p2 = _pi() / 2
    want = [_bits(float(n * p2)) >> 32 for n in range(1, 33)]
    assert list(fdlibm.NPIO2_HW) == want


def test_pi_and_ln2_constants() -> None:
    pi, ln2 = _pi(), _ln2()
    assert float(pi) == math.pi and float(ln2) == math.log(2)
    f = fdlibm
    assert f._INVPIO2 == float(2 / pi)
    assert f._PIO2_HI == float(pi / 2) and f._PIO4_HI == float(pi / 4)
    assert f._PIO2_LO == float(pi / 2 - Fraction(f._PIO2_HI))
    # pio2_1, pio2_2, pio2_3: leading 33-bit pieces of pi/2; *_t: rounded remainders
    r = pi / 2
    for head, tail, bound in ((f._PIO2_1, f._PIO2_1T, 31), (f._PIO2_2, f._PIO2_2T, 64),
                              (f._PIO2_3, f._PIO2_3T, 97)):  # fmt: skip
        r -= Fraction(head)
        assert 0 <= r < Fraction(1, 2**bound)
        assert tail == float(r)
        assert _bits(head) & 0x1FFFFF == 0
    assert abs(ln2 - Fraction(f._LN2HI)) < Fraction(1, 2**32)
    assert _bits(f._LN2HI) & 0x1FFFFF == 0
    assert f._LN2LO == float(ln2 - Fraction(f._LN2HI))
    assert f._INVLN2 == float(1 / ln2)
    assert f._TWOM1000 == 2.0**-1000 and f._TWO54 == 2.0**54
    assert f._TWO24 == 2.0**24 and f._TWON24 == 2.0**-24
