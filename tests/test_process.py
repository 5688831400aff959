"""Process blocks (blocks.md §15) and fault-vector blocks, against the §17 verification points."""

from __future__ import annotations

import numpy as np
import pytest

from dablib_fmi.sim.process import ProcTran, fsel, nfsel, proc_bv, proc_f7, proc_f16, proc_f18


def test_fsel_nfsel():
    v = fsel(0.7, 13)
    assert v[12] == 0.7 and np.count_nonzero(v) == 1
    assert np.count_nonzero(fsel(0.7, 0)) == 0
    assert nfsel(v, 13) == 0.7 and nfsel(v, 0) == 0.0
    with pytest.raises(ValueError, match="fault selector must be 1..19 or 0"):
        fsel(1.0, 20)
    with pytest.raises(ValueError, match="must have 19 elements"):
        nfsel([0.0] * 18, 3)


@pytest.mark.parametrize("f16, pz", [(0.25, 450000.0), (0.5, 300000.0), (0.75, 150000.0),
                                     (1.0, 0.0), (1.5, 0.0), (-0.2, 600000.0)])
def test_proc_f16(f16, pz):  # blocks.md §17.5
    assert proc_f16(600000.0, fsel(f16, 16)) == pytest.approx(pz, abs=1e-9)


@pytest.mark.parametrize("f7, T", [(0.0, 43.0), (0.001, 243.1), (0.25, 268.0), (0.5, 293.0),
                                   (0.57, 300.0), (1.0, 300.0)])
def test_proc_f7(f7, T):  # blocks.md §17.5
    assert proc_f7(43.0, fsel(f7, 7)) == pytest.approx(T, abs=1e-9)


@pytest.mark.parametrize("f18, xb, fv3", [(0.0, 1.0, 0.0), (0.25, 0.75, 14.8125),
                                          (0.5, 0.5, 29.625), (1.0, 0.0, 59.25)])
def test_proc_f18_and_bv(f18, xb, fv3):  # blocks.md §17.5, §17.6
    assert proc_f18(fsel(f18, 18)) == xb
    assert proc_bv(xb, 3.5e6, 2.6e6, 43.0) == pytest.approx(fv3, abs=1e-4)


def test_proctran_noise_free_table():  # blocks.md §17.4
    tr = ProcTran(scale=40.0, enabled=False, fault=19)
    assert tr.measure(0.0, 10.0, fsel(-0.5, 19)) == 0.375
    assert tr.measure(0.0, 20.0, fsel(-1.0, 19)) == 1.0
    assert tr.measure(0.0, 45.0, fsel(0.5, 19)) == 0.5
    assert ProcTran(scale=1.0, enabled=False).measure(0.0, -0.1) == 0.0


def test_proctran_reproduces_act_noise():
    # Manual §5.7 / blocks.md §3.2: the seed of an Act transducer reproduces its noise series;
    # P1 = 3.5 MPa at t = 0 with seed 123465 gives DGen's P1'(0) = 0.876839745 (§17.3).
    tr = ProcTran(scale=4e6, seed=123465, enabled=True)
    assert abs(tr.measure(0.0, 3.5e6) - 0.876839745) < 1e-9


def test_proctran_bad_scale():
    with pytest.raises(ValueError, match="scale \\(ScFact\\) must be a finite number > 0"):
        ProcTran(scale=0.0)
