"""Bit-exact port of fdlibm 5.3 ``sin``, ``cos``, ``asin``, ``exp`` and ``log``.

fdlibm is the libm that MATLAB and Java's ``StrictMath`` use; the results of this
module are identical, bit for bit, to those of fdlibm 5.3 (and of
``java.lang.StrictMath``), both when compiled with numba and when interpreted.
Every floating-point expression is written in fdlibm's C evaluation order.

Ported from fdlibm 5.3 files s_sin.c, s_cos.c, e_rem_pio2.c, k_rem_pio2.c,
k_sin.c, k_cos.c, e_asin.c, e_exp.c and e_log.c, which carry this notice:

    ====================================================
    Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.

    Developed at SunSoft, a Sun Microsystems, Inc. business.
    Permission to use, copy, modify, and distribute this
    software is freely granted, provided that this notice
    is preserved.
    ====================================================
"""

from __future__ import annotations

import math
import struct

import numpy as np

from ._jit import JIT, f2i, i2f, njit

__all__ = ["sin", "sin_cw", "cos", "asin", "exp", "log", "rem_pio2", "kernel_rem_pio2"]


def _d(hi: int, lo: int) -> float:
    """The double with high word ``hi`` and low word ``lo`` (import-time helper)."""
    return struct.unpack("<d", struct.pack("<Q", (hi << 32) | lo))[0]


def _table(text: str) -> tuple[float, ...]:
    """The doubles of a constant table, one a line as fdlibm's sources define them: the high
    and the low 32-bit word in hex, then the printed decimal value (import-time helper).

    Each decimal must round to its words: a mistyped digit fails at import with a clear error
    instead of silently changing a constant's bits.
    """
    out = []
    for line in text.strip().splitlines():
        hi, lo, dec = line.split()
        value = _d(int(hi, 16), int(lo, 16))
        if float(dec) != value:
            raise ValueError(f"fdlibm constant {hi} {lo} is {value!r}, its decimal says {dec}")
        out.append(value)
    return tuple(out)


# ---------------------------------------------------------------- word access


@njit
def _hi(x: float) -> int:
    """fdlibm ``__HI(x)``: the signed high 32-bit word of ``x``."""
    return f2i(x) >> 32


@njit
def _lo(x: float) -> int:
    """fdlibm ``__LO(x)``: the unsigned low 32-bit word of ``x``."""
    return f2i(x) & 0xFFFFFFFF


@njit
def _from_words(hi: int, lo: int) -> float:
    """The double with high word ``hi`` (taken mod 2**32) and low word ``lo``."""
    shi = ((hi & 0xFFFFFFFF) ^ 0x80000000) - 0x80000000  # signed 32-bit
    return i2f((shi << 32) | (lo & 0xFFFFFFFF))


@njit
def _set_hi(x: float, hi: int) -> float:
    """``x`` with its high word replaced by ``hi``."""
    return _from_words(hi, _lo(x))


@njit
def _set_lo(x: float, lo: int) -> float:
    """``x`` with its low word replaced by ``lo``."""
    return _from_words(_hi(x), lo)


@njit
def _trunc(x: float) -> float:
    """C ``(double)((int)x)`` for |x| < 2**31 (one rounding instruction when compiled)."""
    return float(np.trunc(x))


@njit
def _scalbn(x: float, n: int) -> float:
    """``x * 2**n`` for -1022 <= n <= 1023 and normal ``x*2**n`` (exact, as s_scalbn.c)."""
    return x * i2f((n + 1023) << 52)


# ----------------------------------------------------- work arrays of k_rem_pio2

if JIT:
    from numba import types
    from numba.core import cgutils
    from numba.extending import intrinsic
    from numba.np.arrayobj import populate_array

    def _stack_array(nbtype: types.Type):
        """An intrinsic returning a C array of 20 ``nbtype`` on the caller's stack.

        The array has no meminfo (nothing to free), so it is valid in functions compiled
        without reference counting too (``_nrt=False``).
        """
        arrty = types.Array(nbtype, 1, "C")

        @intrinsic
        def stack20(typingctx):
            def codegen(context, builder, signature, args):
                dtype = context.get_data_type(nbtype)
                data = cgutils.alloca_once(builder, dtype, size=20)
                size = context.get_abi_sizeof(dtype)
                ary = context.make_array(arrty)(context, builder)
                intp = context.get_value_type(types.intp)
                populate_array(
                    ary,
                    data=data,
                    shape=cgutils.pack_array(builder, [intp(20)]),
                    strides=cgutils.pack_array(builder, [intp(size)]),
                    itemsize=intp(size),
                    meminfo=None,
                )
                return ary._getvalue()

            return arrty(), codegen

        return stack20

    # the intrinsic is called directly (no function returns the array): the alloca lands in
    # the frame of the caller, kernel_rem_pio2
    _work_f64 = _stack_array(types.float64)
    _work_i64 = _stack_array(types.int64)

else:

    def _work_f64() -> np.ndarray:
        """A float64[20] scratch array."""
        return np.empty(20, dtype=np.float64)

    def _work_i64() -> np.ndarray:
        """An int64[20] scratch array."""
        return np.empty(20, dtype=np.int64)


# ------------------------------------------------------------------ constants

_HALF = 0.5
_TWO24 = _d(0x41700000, 0x00000000)  # 1.67772160000000000000e+07
_TWON24 = _d(0x3E700000, 0x00000000)  # 5.96046447753906250000e-08

# k_sin.c
_S1, _S2, _S3, _S4, _S5, _S6 = _table("""
    BFC55555 55555549 -1.66666666666666324348e-01
    3F811111 1110F8A6  8.33333333332248946124e-03
    BF2A01A0 19C161D5 -1.98412698298579493134e-04
    3EC71DE3 57B1FE7D  2.75573137070700676789e-06
    BE5AE5E6 8A2B9CEB -2.50507602534068634195e-08
    3DE5D93A 5ACFD57C  1.58969099521155010221e-10
""")

# k_cos.c
_C1, _C2, _C3, _C4, _C5, _C6 = _table("""
    3FA55555 5555554C  4.16666666666666019037e-02
    BF56C16C 16C15177 -1.38888888888741095749e-03
    3EFA01A0 19CB1590  2.48015872894767294178e-05
    BE927E4F 809C52AD -2.75573143513906633035e-07
    3E21EE9E BDB4B1C4  2.08757232129817482790e-09
    BDA8FAE9 BE8838D4 -1.13596475577881948265e-11
""")

# e_rem_pio2.c
_INVPIO2, _PIO2_1, _PIO2_1T, _PIO2_2, _PIO2_2T, _PIO2_3, _PIO2_3T = _table("""
    3FE45F30 6DC9C883  6.36619772367581382433e-01
    3FF921FB 54400000  1.57079632673412561417e+00
    3DD0B461 1A626331  6.07710050650619224932e-11
    3DD0B461 1A600000  6.07710050630396597660e-11
    3BA3198A 2E037073  2.02226624879595063154e-21
    3BA3198A 2E000000  2.02226624871116645580e-21
    397B839A 252049C1  8.47842766036889956997e-32
""")

#: 2/pi in hex: its first 396 hex digits (1584 bits), read as 66 entries of 24 bits.
_TWO_OVER_PI_HEX = (
    "A2F9836E4E441529FC2757D1F534DDC0DB6295993C439041FE5163ABDEBBC561B7"
    "246E3A424DD2E006492EEA09D1921CFE1DEB1CB129A73EE88235F52EBB4484E99C"
    "7026B45F7E413991D639835339F49C845F8BBDF9283B1FF897FFDE05980FEF2F11"
    "8B5A0A6D1F6D367ECF27CB09B74F463F669E5FEA2D7527BAC7EBE5F17B3D0739F7"
    "8A5292EA6BFB5FB11F8D5D0856033046FC7B6BABF0CFBC209AF4361DA9E391615E"
    "E61B086599855F14A068408DFFD8804D73273106061556CA73A8C960E27BC08C6B"
)
TWO_OVER_PI = np.array(
    [int(_TWO_OVER_PI_HEX[i:i + 6], 16) for i in range(0, 396, 6)], dtype=np.int64)
#: The same 24-bit pieces as doubles (exact conversions), read without int->float conversion.
TWO_OVER_PI_F = TWO_OVER_PI.astype(np.float64)

#: High words of n*pi/2, n = 1..32.
NPIO2_HW = np.array(
    [
        0x3FF921FB, 0x400921FB, 0x4012D97C, 0x401921FB, 0x401F6A7A, 0x4022D97C,
        0x4025FDBB, 0x402921FB, 0x402C463A, 0x402F6A7A, 0x4031475C, 0x4032D97C,
        0x40346B9C, 0x4035FDBB, 0x40378FDB, 0x403921FB, 0x403AB41B, 0x403C463A,
        0x403DD85A, 0x403F6A7A, 0x40407E4C, 0x4041475C, 0x4042106C, 0x4042D97C,
        0x4043A28C, 0x40446B9C, 0x404534AC, 0x4045FDBB, 0x4046C6CB, 0x40478FDB,
        0x404858EB, 0x404921FB,
    ],
    dtype=np.int64,
)  # fmt: skip

# k_rem_pio2.c
_INIT_JK = np.array([2, 3, 4, 6], dtype=np.int64)
#: pi/2 in 24-bit pieces (8 doubles, each with only its leading 24 bits non-zero).
PIO2_TABLE = np.array(_table("""
    3FF921FB 40000000  1.57079625129699707031e+00
    3E74442D 00000000  7.54978941586159635335e-08
    3CF84698 80000000  5.39030252995776476554e-15
    3B78CC51 60000000  3.28200341580791294123e-22
    39F01B83 80000000  1.27065575308067607349e-29
    387A2520 40000000  1.22933308981111328932e-36
    36E38222 80000000  2.73370053816464559624e-44
    3569F31D 00000000  2.16741683877804819444e-51
"""))

# e_asin.c
_HUGE = 1.0e300
_PIO2_HI = _d(0x3FF921FB, 0x54442D18)  # 1.57079632679489655800e+00
_PIO2_LO = _d(0x3C91A626, 0x33145C07)  # 6.12323399573676603587e-17
_PIO4_HI = _d(0x3FE921FB, 0x54442D18)  # 7.85398163397448278999e-01
_PS0, _PS1, _PS2, _PS3, _PS4, _PS5, _QS1, _QS2, _QS3, _QS4 = _table("""
    3FC55555 55555555  1.66666666666666657415e-01
    BFD4D612 03EB6F7D -3.25565818622400915405e-01
    3FC9C155 0E884455  2.01212532134862925881e-01
    BFA48228 B5688F3B -4.00555345006794114027e-02
    3F49EFE0 7501B288  7.91534994289814532176e-04
    3F023DE1 0DFDF709  3.47933107596021167570e-05
    C0033A27 1C8A2D4B -2.40339491173441421878e+00
    40002AE5 9C598AC8  2.02094576023350569471e+00
    BFE6066C 1B8D0159 -6.88283971605453293030e-01
    3FB3B8C5 B12E9282  7.70381505559019352791e-02
""")

# sin_cw: pi/2 = CW_P1 + CW_P2 + CW_P3 + CW_P4 + CW_T5 (P1..P4 short: n*Pi exact for n < 2**25):
# 27, 20, 25 and 28 significant bits, then the rounded remainder; and
# _PIO4_LO = pi/4 - _PIO4_HI, rounded (= _PIO2_LO / 2).  Decimals: Python repr.
_CW_P1, _CW_P2, _CW_P3, _CW_P4, _CW_T5, _PIO4_LO = _table("""
    3FF921FB 54000000  1.570796325802803
    3E110B46 00000000  9.920935184482005e-10
    3C91A626 30000000  6.123233932053594e-17
    3AE8A2E0 36000000  6.36831714766992e-25
    39207344 A4093822  1.5841030061604075e-33
    3C81A626 33145C07  3.061616997868383e-17
""")

# e_exp.c
_TWOM1000 = _d(0x01700000, 0x00000000)  # 9.33263618503218878990e-302 = 2**-1000
_O_THRESHOLD = _d(0x40862E42, 0xFEFA39EF)  # 7.09782712893383973096e+02
_U_THRESHOLD = _d(0xC0874910, 0xD52D3051)  # -7.45133219101941108420e+02
_LN2HI, _LN2LO, _INVLN2, _P1, _P2, _P3, _P4, _P5 = _table("""
    3FE62E42 FEE00000  6.93147180369123816490e-01
    3DEA39EF 35793C76  1.90821492927058770002e-10
    3FF71547 652B82FE  1.44269504088896338700e+00
    3FC55555 5555553E  1.66666666666666019037e-01
    BF66C16C 16BEBD93 -2.77777777770155933842e-03
    3F11566A AF25DE2C  6.61375632143793436117e-05
    BEBBBD41 C5D26BF1 -1.65339022054652515390e-06
    3E663769 72BEA4D0  4.13813679705723846039e-08
""")

# e_log.c (ln2_hi/ln2_lo are the same doubles as e_exp.c's ln2HI[0]/ln2LO[0])
_TWO54 = _d(0x43500000, 0x00000000)  # 1.80143985094819840000e+16
_LG1, _LG2, _LG3, _LG4, _LG5, _LG6, _LG7 = _table("""
    3FE55555 55555593  6.666666666666735130e-01
    3FD99999 9997FA04  3.999999999940941908e-01
    3FD24924 94229359  2.857142874366239149e-01
    3FCC71C5 1D8E78AF  2.222219843214978396e-01
    3FC74664 96CB03DE  1.818357216161805012e-01
    3FC39A09 D078C69F  1.531383769920937332e-01
    3FC2F112 DF3E5244  1.479819860511658591e-01
""")
_THIRD = 0.33333333333333333  # the literal in e_log.c


# -------------------------------------------------------------------- kernels


@njit
def _kernel_sin(x: float, y: float, iy: int) -> float:
    """fdlibm ``__kernel_sin``: sin(x+y) on [-pi/4, pi/4]; ``iy=0`` means y is 0."""
    ix = _hi(x) & 0x7FFFFFFF
    if ix < 0x3E400000:  # |x| < 2**-27
        return x
    z = x * x
    v = z * x
    r = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    if iy == 0:
        return x + v * (_S1 + z * r)
    return x - ((z * (_HALF * y - v * r) - y) - v * _S1)


@njit
def _kernel_cos(x: float, y: float) -> float:
    """fdlibm ``__kernel_cos``: cos(x+y) on [-pi/4, pi/4]."""
    ix = _hi(x) & 0x7FFFFFFF
    if ix < 0x3E400000:  # |x| < 2**-27
        return 1.0
    z = x * x
    r = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    if ix < 0x3FD33333:  # |x| < 0.3
        return 1.0 - (0.5 * z - (z * r - x * y))
    if ix > 0x3FE90000:  # |x| > 0.78125
        qx = 0.28125
    else:
        qx = _from_words(ix - 0x00200000, 0)  # x/4
    hz = 0.5 * z - qx
    a = 1.0 - qx
    return a - (hz - (z * r - x * y))


@njit(specialise=True)
def kernel_rem_pio2(
    x: tuple[float, float, float], e0: int, nx: int, prec: int
) -> tuple[int, float, float]:
    """fdlibm ``__kernel_rem_pio2(x, y, e0, nx, prec, two_over_pi)`` for prec 0..2.

    ``x`` holds the ``nx`` 24-bit pieces of the argument scaled by 2**-e0.
    Returns ``(n & 7, y[0], y[1])`` (``y[1]`` is 0 for ``prec == 0``).
    """
    ipio2 = TWO_OVER_PI_F
    # iq[20], f[20], fq[20], q[20]: on the stack when compiled (no heap allocation)
    iq = _work_i64()
    f = _work_f64()
    fq = _work_f64()
    q = _work_f64()

    jk = _INIT_JK[prec]
    jp = jk

    # determine jx, jv, q0; note that 3 > q0
    jx = nx - 1
    jv = (e0 - 3) // 24 if e0 >= 3 else 0  # C division truncates; jv<0 -> 0
    q0 = e0 - 24 * (jv + 1)

    # set up f[0] to f[jx+jk] where f[jx+jk] = ipio2[jv+jk]
    j = jv - jx
    m = jx + jk
    for i in range(m + 1):
        f[i] = 0.0 if j < 0 else ipio2[j]
        j += 1

    # compute q[0], q[1], ... q[jk]
    for i in range(jk + 1):
        fw = 0.0
        for j in range(jx + 1):
            fw += x[j] * f[jx + i - j]
        q[i] = fw

    jz = jk
    while True:  # recompute:
        # distill q[] into iq[] reversingly
        i = 0
        j = jz
        z = q[jz]
        while j > 0:
            fw = _trunc(_TWON24 * z)
            iq[i] = int(z - _TWO24 * fw)
            z = q[j - 1] + fw
            i += 1
            j -= 1

        # compute n
        z = _scalbn(z, q0)  # actual value of z
        z -= 8.0 * float(math.floor(z * 0.125))  # trim off integer >= 8
        n = int(z)
        z -= float(n)
        ih = 0
        if q0 > 0:  # need iq[jz-1] to determine n
            i = iq[jz - 1] >> (24 - q0)
            n += i
            iq[jz - 1] -= i << (24 - q0)
            ih = iq[jz - 1] >> (23 - q0)
        elif q0 == 0:
            ih = iq[jz - 1] >> 23
        elif z >= 0.5:
            ih = 2

        if ih > 0:  # q > 0.5
            n += 1
            carry = 0
            for i in range(jz):  # compute 1-q
                j = iq[i]
                if carry == 0:
                    if j != 0:
                        carry = 1
                        iq[i] = 0x1000000 - j
                else:
                    iq[i] = 0xFFFFFF - j
            if q0 > 0:  # rare case: chance is 1 in 12
                if q0 == 1:
                    iq[jz - 1] &= 0x7FFFFF
                elif q0 == 2:
                    iq[jz - 1] &= 0x3FFFFF
            if ih == 2:
                z = 1.0 - z
                if carry != 0:
                    z -= _scalbn(1.0, q0)

        # check if recomputation is needed
        if z == 0.0:
            j = 0
            for i in range(jz - 1, jk - 1, -1):
                j |= iq[i]
            if j == 0:  # need recomputation
                k = 1
                while iq[jk - k] == 0:  # k = no. of terms needed
                    k += 1
                for i in range(jz + 1, jz + k + 1):  # add q[jz+1] to q[jz+k]
                    f[jx + i] = ipio2[jv + i]
                    fw = 0.0
                    for j in range(jx + 1):
                        fw += x[j] * f[jx + i - j]
                    q[i] = fw
                jz += k
                continue
        break

    # chop off zero terms
    if z == 0.0:
        jz -= 1
        q0 -= 24
        while iq[jz] == 0:
            jz -= 1
            q0 -= 24
    else:  # break z into 24-bit if necessary
        z = _scalbn(z, -q0)
        if z >= _TWO24:
            fw = _trunc(_TWON24 * z)
            iq[jz] = int(z - _TWO24 * fw)
            jz += 1
            q0 += 24
            iq[jz] = int(fw)
        else:
            iq[jz] = int(z)

    # convert integer "bit" chunk to floating-point value
    fw = _scalbn(1.0, q0)
    for i in range(jz, -1, -1):
        q[i] = fw * float(iq[i])
        fw *= _TWON24

    # compute PIo2[0,...,jp]*q[jz,...,0]
    for i in range(jz, -1, -1):
        fw = 0.0
        k = 0
        while k <= jp and k <= jz - i:
            fw += PIO2_TABLE[k] * q[i + k]
            k += 1
        fq[jz - i] = fw

    # compress fq[] into y[]
    fw = 0.0
    for i in range(jz, -1, -1):
        fw += fq[i]
    y0 = fw if ih == 0 else -fw
    y1 = 0.0
    if prec > 0:
        fw = fq[0] - fw
        for i in range(1, jz + 1):
            fw += fq[i]
        y1 = fw if ih == 0 else -fw
    return int(n & 7), float(y0), float(y1)


@njit
def rem_pio2(x: float) -> tuple[int, float, float]:
    """fdlibm ``__ieee754_rem_pio2``: ``(n, y0, y1)`` with x - n*pi/2 = y0 + y1."""
    hx = _hi(x)
    ix = hx & 0x7FFFFFFF
    if ix <= 0x3FE921FB:  # |x| ~<= pi/4, no need for reduction
        return 0, x, 0.0
    if ix < 0x4002D97C:  # |x| < 3pi/4, special case with n=+-1
        if hx > 0:
            z = x - _PIO2_1
            if ix != 0x3FF921FB:  # 33+53 bit pi is good enough
                y0 = z - _PIO2_1T
                y1 = (z - y0) - _PIO2_1T
            else:  # near pi/2, use 33+33+53 bit pi
                z -= _PIO2_2
                y0 = z - _PIO2_2T
                y1 = (z - y0) - _PIO2_2T
            return 1, y0, y1
        z = x + _PIO2_1
        if ix != 0x3FF921FB:
            y0 = z + _PIO2_1T
            y1 = (z - y0) + _PIO2_1T
        else:
            z += _PIO2_2
            y0 = z + _PIO2_2T
            y1 = (z - y0) + _PIO2_2T
        return -1, y0, y1
    if ix <= 0x413921FB:  # |x| ~<= 2^19*(pi/2), medium size
        t = abs(x)
        n = int(t * _INVPIO2 + _HALF)
        fn = float(n)
        r = t - fn * _PIO2_1
        w = fn * _PIO2_1T  # 1st round good to 85 bit
        if n < 32 and ix != NPIO2_HW[n - 1]:
            y0 = r - w  # quick check no cancellation
        else:
            j = ix >> 20
            y0 = r - w
            i = j - ((_hi(y0) >> 20) & 0x7FF)
            if i > 16:  # 2nd iteration needed, good to 118
                t = r
                w = fn * _PIO2_2
                r = t - w
                w = fn * _PIO2_2T - ((t - r) - w)
                y0 = r - w
                i = j - ((_hi(y0) >> 20) & 0x7FF)
                if i > 49:  # 3rd iteration need, 151 bits acc
                    t = r  # will cover all possible cases
                    w = fn * _PIO2_3
                    r = t - w
                    w = fn * _PIO2_3T - ((t - r) - w)
                    y0 = r - w
        y1 = (r - y0) - w
        if hx < 0:
            return -n, -y0, -y1
        return n, y0, y1
    # all other (large) arguments
    if ix >= 0x7FF00000:  # x is inf or NaN
        return 0, x - x, x - x
    # set z = scalbn(|x|, ilogb(x)-23)
    e0 = (ix >> 20) - 1046  # e0 = ilogb(z)-23
    z = _from_words(ix - (e0 << 20), _lo(x))
    tx0 = _trunc(z)
    z = (z - tx0) * _TWO24
    tx1 = _trunc(z)
    z = (z - tx1) * _TWO24
    tx2 = z
    nx = 3
    if tx2 == 0.0:  # skip zero terms
        nx = 2
        if tx1 == 0.0:
            nx = 1
    n, y0, y1 = kernel_rem_pio2((tx0, tx1, tx2), e0, nx, 2)
    if hx < 0:
        return -n, -y0, -y1
    return n, y0, y1


# ------------------------------------------------------------ public functions


@njit
def sin(x: float) -> float:
    """fdlibm 5.3 ``sin`` (s_sin.c)."""
    ix = _hi(x) & 0x7FFFFFFF
    if ix <= 0x3FE921FB:  # |x| ~< pi/4
        return _kernel_sin(x, 0.0, 0)
    if ix >= 0x7FF00000:  # sin(Inf or NaN) is NaN
        return x - x
    n, y0, y1 = rem_pio2(x)
    v = _kernel_cos(y0, y1) if n & 1 else _kernel_sin(y0, y1, 1)  # quadrants 1, 3: cos
    return -v if n & 2 else v  # quadrants 2, 3: negated


@njit
def _cw_reduce(x: float, fn: float) -> tuple[float, float]:
    """x - fn*(pi/2) as a normalised double-double (hi, lo), for 0 <= fn < 2**25.

    Five-piece Cody-Waite: the products fn*CW_P1..fn*CW_P4 and the first two differences are
    exact; two TwoSums and the rounded fn*CW_T5 leave an error ~2**-107*|r| + 2**-136.
    """
    a = x - fn * _CW_P1  # exact
    b = a - fn * _CW_P2  # exact
    p = fn * _CW_P3  # exact
    s1 = b - p
    bb = s1 - b
    e1 = (b - (s1 - bb)) + (-p - bb)  # TwoSum(b, -p) error
    p = fn * _CW_P4  # exact
    s2 = s1 - p
    bb = s2 - s1
    e2 = (s1 - (s2 - bb)) + (-p - bb)  # TwoSum(s1, -p) error
    tail = (e1 + e2) - fn * _CW_T5
    rh = s2 + tail
    rl = tail - (rh - s2)
    return rh, rl


@njit
def sin_cw(x: float) -> float:
    """fdlibm ``sin`` with a Cody-Waite reduction for 2**19*pi/2 < x < 2**25 (high word range).

    In that range fdlibm reduces with ``__kernel_rem_pio2``; here the reduced argument r is
    computed with a five-piece Cody-Waite reduction instead, n fixed to fdlibm's choice (the
    nearest integer to x*2/pi) by a double-double comparison of |r| with pi/4, and y0 rounded
    as k_rem_pio2's last summation rounds it ("emu2" of the note on the sine reduction):
    y0 = fl(fq0 + fl(|r| - fq0)), where fq0 = PIo2[0]*(|r|/(pi/2) cut to the leading
    24-bit chunk of k_rem_pio2's chunk grid).  y1 is |r| - y0 (not fdlibm's y1, which differs
    by ~2**-92; sin rounds the same).

    Bit-identical to :func:`sin` on every stage argument (2*pi*50)*t of the ode4 and ode5
    grids with h = 0.0025 s up to t = 86 400 s (checked exhaustively by the tests); not
    proven for other arguments, so callers use it only there.  Every other argument
    (outside the high-word range, negative, Inf, NaN) is handed to :func:`sin`.
    """
    hx = _hi(x)
    if hx <= 0x413921FB or hx >= 0x41800000:
        return sin(x)
    fn = _trunc(x * _INVPIO2 + _HALF)
    rh, rl = _cw_reduce(x, fn)
    if rh > _PIO4_HI or (rh == _PIO4_HI and rl > _PIO4_LO):
        fn += 1.0
        rh, rl = _cw_reduce(x, fn)
    elif rh < -_PIO4_HI or (rh == -_PIO4_HI and rl < -_PIO4_LO):
        fn -= 1.0
        rh, rl = _cw_reduce(x, fn)
    neg = rh < 0.0
    ra = -rh if neg else rh
    rla = -rl if neg else rl
    # k_rem_pio2's chunk grid: exponents q0 + 24*m, q0 = ilogb(x) - 47; the leading chunk of
    # the fraction |r|/(pi/2) is its truncation to the grid of the chunk holding its top bit
    u = ra * _INVPIO2
    g0 = ((hx >> 20) - 1023) - 47
    eu = ((f2i(u) >> 52) & 0x7FF) - 1023
    ge = g0 + 24 * ((eu - g0) // 24)
    top = _scalbn(float(np.floor(_scalbn(u, -ge))), ge)
    fq0 = PIO2_TABLE[0] * top  # exact: 24 x 24 bits
    # y0 = fl(fq0 + fl(|r| - fq0)), |r| = ra + rla
    s = ra - fq0
    bb = s - ra
    e = (ra - (s - bb)) + (-fq0 - bb)  # TwoSum(ra, -fq0) error
    y0 = fq0 + (s + (e + rla))
    y1 = (ra - y0) + rla
    if neg:
        y0 = -y0
        y1 = -y1
    n = int(fn)
    v = _kernel_cos(y0, y1) if n & 1 else _kernel_sin(y0, y1, 1)  # quadrants 1, 3: cos
    return -v if n & 2 else v  # quadrants 2, 3: negated


@njit
def cos(x: float) -> float:
    """fdlibm 5.3 ``cos`` (s_cos.c)."""
    ix = _hi(x) & 0x7FFFFFFF
    if ix <= 0x3FE921FB:  # |x| ~< pi/4
        return _kernel_cos(x, 0.0)
    if ix >= 0x7FF00000:  # cos(Inf or NaN) is NaN
        return x - x
    n, y0, y1 = rem_pio2(x)
    n += 1  # cos(n*pi/2 + r) = sin((n+1)*pi/2 + r): s_sin.c's switch at n + 1
    v = _kernel_cos(y0, y1) if n & 1 else _kernel_sin(y0, y1, 1)  # quadrants 1, 3: cos
    return -v if n & 2 else v  # quadrants 2, 3: negated


@njit
def asin(x: float) -> float:
    """fdlibm 5.3 ``asin`` (e_asin.c)."""
    hx = _hi(x)
    ix = hx & 0x7FFFFFFF
    if ix >= 0x3FF00000:  # |x| >= 1
        if ((ix - 0x3FF00000) | _lo(x)) == 0:  # asin(1) = +-pi/2 with inexact
            return x * _PIO2_HI + x * _PIO2_LO
        return math.nan  # asin(|x|>1) is NaN: (x-x)/(x-x)
    if ix < 0x3FE00000:  # |x| < 0.5
        if ix < 0x3E400000:  # |x| < 2**-27: huge+x > one
            return x
        t = x * x
        p = t * (_PS0 + t * (_PS1 + t * (_PS2 + t * (_PS3 + t * (_PS4 + t * _PS5)))))
        q = 1.0 + t * (_QS1 + t * (_QS2 + t * (_QS3 + t * _QS4)))
        w = p / q
        return x + x * w
    # 1 > |x| >= 0.5
    w = 1.0 - abs(x)
    t = w * 0.5
    p = t * (_PS0 + t * (_PS1 + t * (_PS2 + t * (_PS3 + t * (_PS4 + t * _PS5)))))
    q = 1.0 + t * (_QS1 + t * (_QS2 + t * (_QS3 + t * _QS4)))
    s = math.sqrt(t)
    if ix >= 0x3FEF3333:  # |x| > 0.975
        w = p / q
        t = _PIO2_HI - (2.0 * (s + s * w) - _PIO2_LO)
    else:
        w = _set_lo(s, 0)
        c = (t - w * w) / (s + w)
        r = p / q
        p = 2.0 * s * r - (_PIO2_LO - 2.0 * c)
        q = _PIO4_HI - 2.0 * w
        t = _PIO4_HI - (p - q)
    if hx > 0:
        return t
    return -t


@njit
def exp(x: float) -> float:
    """fdlibm 5.3 ``exp`` (e_exp.c)."""
    hx = _hi(x)
    xsb = (hx >> 31) & 1  # sign bit of x
    hx &= 0x7FFFFFFF  # high word of |x|

    # filter out non-finite argument
    if hx >= 0x40862E42:  # |x| >= 709.78...
        if hx >= 0x7FF00000:
            if ((hx & 0xFFFFF) | _lo(x)) != 0:
                return x + x  # NaN
            return x if xsb == 0 else 0.0  # exp(+-inf) = {inf, 0}
        if x > _O_THRESHOLD:
            return math.inf  # overflow: huge*huge
        if x < _U_THRESHOLD:
            return 0.0  # underflow: twom1000*twom1000

    # argument reduction
    k = 0
    hi = 0.0
    lo = 0.0
    if hx > 0x3FD62E42:  # |x| > 0.5 ln2
        if hx < 0x3FF0A2B2:  # and |x| < 1.5 ln2
            if xsb == 0:
                hi = x - _LN2HI
                lo = _LN2LO
                k = 1
            else:
                hi = x - -_LN2HI
                lo = -_LN2LO
                k = -1
        else:
            k = int(_INVLN2 * x + (0.5 if xsb == 0 else -0.5))
            t = float(k)
            hi = x - t * _LN2HI  # t*ln2HI is exact here
            lo = t * _LN2LO
        x = hi - lo
    elif hx < 0x3E300000:  # |x| < 2**-28
        return 1.0 + x  # trigger inexact

    # x is now in primary range
    t = x * x
    c = x - t * (_P1 + t * (_P2 + t * (_P3 + t * (_P4 + t * _P5))))
    if k == 0:
        return 1.0 - ((x * c) / (c - 2.0) - x)
    y = 1.0 - ((lo - (x * c) / (2.0 - c)) - hi)
    if k >= -1021:
        return i2f(f2i(y) + (k << 52))  # add k to y's exponent
    return i2f(f2i(y) + ((k + 1000) << 52)) * _TWOM1000


@njit
def log(x: float) -> float:
    """fdlibm 5.3 ``log`` (e_log.c)."""
    hx = _hi(x)
    lx = _lo(x)

    k = 0
    if hx < 0x00100000:  # x < 2**-1022
        if ((hx & 0x7FFFFFFF) | lx) == 0:
            return -math.inf  # log(+-0) = -inf: -two54/zero
        if hx < 0:
            return math.nan  # log(-#) = NaN: (x-x)/zero
        k -= 54
        x *= _TWO54  # subnormal number, scale up x
        hx = _hi(x)
    if hx >= 0x7FF00000:
        return x + x
    k += (hx >> 20) - 1023
    hx &= 0x000FFFFF
    i = (hx + 0x95F64) & 0x100000
    x = _set_hi(x, hx | (i ^ 0x3FF00000))  # normalize x or x/2
    k += i >> 20
    f = x - 1.0
    if (0x000FFFFF & (2 + hx)) < 3:  # |f| < 2**-20
        if f == 0.0:
            if k == 0:
                return 0.0
            dk = float(k)
            return dk * _LN2HI + dk * _LN2LO
        R = f * f * (0.5 - _THIRD * f)
        if k == 0:
            return f - R
        dk = float(k)
        return dk * _LN2HI - ((R - dk * _LN2LO) - f)
    s = f / (2.0 + f)
    dk = float(k)
    z = s * s
    i = hx - 0x6147A
    w = z * z
    j = 0x6B851 - hx
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    i |= j
    R = t2 + t1
    if i > 0:
        hfsq = 0.5 * f * f
        if k == 0:
            return f - (hfsq - s * (hfsq + R))
        return dk * _LN2HI - ((hfsq - (s * (hfsq + R) + dk * _LN2LO)) - f)
    if k == 0:
        return f - s * (f - R)
    return dk * _LN2HI - ((s * (f - R) - dk * _LN2LO) - f)
