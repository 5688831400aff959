"""DGen: inputs, noise channels, fault output, reproducibility (blocks.md §13, §17.1-§17.3)."""

from __future__ import annotations

import numpy as np
import pytest

from dablib_fmi import dgen

# blocks.md §17.3: DGen outputs with noise (independent of the actuator dynamics).
TABLE_17_3 = {
    0: (0.500000000, 0.876839745, 0.650831841, 0.214553371),
    1: (0.515697630, 0.900653261, 0.656033153, 0.215096353),
    2: (0.531333308, 0.915667577, 0.645011731, 0.214276120),
    3: (0.546845329, 0.917535401, 0.650341198, 0.214058242),
    4: (0.562172472, 0.900864792, 0.657511808, 0.215985468),
    5: (0.577254249, 0.874447524, 0.646725718, 0.213195483),
    10: (0.646946313, 0.876512405, 0.657570885, 0.215128336),
    100: (0.500000000, 0.872890639, 0.645108362, 0.212623396),
    900: (0.500000000, 0.873819764, 0.651269488, 0.215475394),
    1000: (0.500000000, 0.872964028, 0.658140448, 0.216577985),
    1500: (0.500000000, 0.871605038, 0.652918533, 0.215046591),
}


@pytest.fixture(scope="module")
def f13():
    return dgen(13, "incipient", t_stop=1724.0)


@pytest.mark.parametrize("t", sorted(TABLE_17_3))
def test_noise_channels(f13, t):
    row = f13.data[t]
    for name, ref in zip(("CV", "P1_meas", "P2_meas", "T1_meas"), TABLE_17_3[t]):
        assert abs(row[name] - ref) < 1e-9, (name, t)


def test_startup_measurements(f13):
    # §17.3: X'(0) is pure noise sigma*z0 of seed 43543513; F' clamped at 1 during start-up,
    # F'(2) = 1 + sigma*z800 of seed 324125.
    assert abs(f13["X_meas"][0] - 0.001590436412) < 1e-12
    assert f13["F_meas"][0] == 1.0 and f13["F_meas"][1] == 1.0 and f13["F_meas"][3] == 1.0
    assert abs(f13["F_meas"][2] - 0.999757607578) < 1e-12


def test_fault_column(f13):
    # §17.1: the f13 incipient column equals clamp((t - 900)/900, 0, 1) to ~1e-16.
    t = f13["t"]
    assert np.max(np.abs(f13["f"] - np.clip((t - 900.0) / 900.0, 0.0, 1.0))) < 2e-16
    assert abs(f13["f"][901] - 0.001111111111) < 1e-12
    assert abs(f13["f"][1724] - 0.915555555556) < 1e-12


def test_output_rows_and_sampling(f13):
    assert np.array_equal(f13["t"], np.arange(1725.0))
    assert f13.names == ("t", "CV", "P1_meas", "P2_meas", "X_meas", "F_meas", "T1_meas", "f")


def test_default_horizons():
    assert len(dgen(1, "abrupt-small", t_stop=None, step_size=0.0025).data) == 1501


def test_negative_direction_and_abrupt_onset():
    r = dgen(19, "abrupt-large", t_stop=902.0)
    # §13.4: f19 has direction -1; abrupt faults are 0 at t = From = 900 s.
    assert r["f"][900] == 0.0 and r["f"][901] == -0.75
    # §16 item 1: F' = min(1, F/40*(1 + 0.75)) reads higher once the fault is on.
    assert r["F_meas"][901] >= min(1.0, r["F_meas"][899])


def test_consistency_reproducible_bit_for_bit():
    a = dgen(4, "incipient", t_stop=120.0)
    b = dgen(4, "incipient", t_stop=120.0)
    assert a.data.tobytes() == b.data.tobytes()


def test_noise_seed_changes_noise_not_statistics():
    a = dgen(None, "abrupt-small", t_stop=1500.0)
    b = dgen(None, "abrupt-small", t_stop=1500.0, noise_seed=12345)
    # P2' = P2/4e6 + noise at integer seconds (the 50 Hz sine vanishes there, §3.1).
    assert not np.array_equal(a["P2_meas"], b["P2_meas"])
    assert np.array_equal(a["CV"], b["CV"])
    p2 = (26000.0 * np.sin(2.0 * a["t"]) + 2600000.0) / 4e6
    for run in (a, b):
        resid = run["P2_meas"] - p2
        assert abs(resid.mean()) < 3 * 1.414e-3 / np.sqrt(resid.size)
        assert abs(resid.std() - 1.414214e-3) < 0.1 * 1.414214e-3


def test_ode5_differs_from_ode4():
    # core-actuator.md §7.7: ode4 instead of ode5 differs in X' within seconds.
    a = dgen(13, "incipient", t_stop=20.0)
    b = dgen(13, "incipient", t_stop=20.0, solver="ode5")
    assert np.array_equal(a["CV"], b["CV"])
    assert not np.array_equal(a["X_meas"], b["X_meas"])
