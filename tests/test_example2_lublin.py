"""Example II: Act driven by one hour of real Actuator 3 data (examples.md §2).

Inputs CV = CV_pct/100, P1 = P1_kPa*1000, P2 = P2_kPa*1000, T1 = T1_degC, linearly
interpolated between the 1-s samples (Simulink From File); noise off; ode4, h = 0.0025 s.
The thresholds are those of examples.md §2 "Python test", step 3, over t in [30, 3599] s.
"""

from __future__ import annotations

import numpy as np
import pytest

from dablib_fmi import Inputs, act


@pytest.fixture(scope="module")
def model(lublin):
    inputs = Inputs(t=lublin["t_s"], CV=lublin["CV_pct"] / 100.0, P1=lublin["P1_kPa"] * 1000.0,
                    P2=lublin["P2_kPa"] * 1000.0, T1=lublin["T1_degC"], interpolation="linear")
    return act(inputs, 3599.0, noise=False)


def test_data_mapping(lublin):
    """Step 1 of examples.md §2: shape, time axis and README statistics."""
    assert lublin.shape == (3600,)
    assert np.array_equal(lublin["t_s"], np.arange(3600.0))
    assert round(float(np.mean(lublin["X_pct"] / 100.0)), 4) == 0.6251
    assert round(float(np.mean(lublin["F_t_per_h"] / 40.0)), 4) == 0.4266


def _errors(model, lublin):
    sel = model["t"] >= 30.0
    x_meas = lublin["X_pct"][sel] / 100.0
    f_meas = lublin["F_t_per_h"][sel] / 40.0
    return sel, x_meas, f_meas, x_meas - model["X_meas"][sel], f_meas - model["F_meas"][sel]


def test_rod_displacement_error(model, lublin):
    sel, x_meas, _, e_x, _ = _errors(model, lublin)
    assert -0.02 <= e_x.mean() <= 0.06
    assert np.sqrt(np.mean(e_x**2)) <= 0.08
    assert np.corrcoef(model["X_meas"][sel], x_meas)[0, 1] >= 0.6
    assert np.percentile(np.abs(e_x), 99) <= 0.25


def test_flow_error(model, lublin):
    sel, _, f_meas, _, e_f = _errors(model, lublin)
    assert -0.06 <= e_f.mean() <= 0.06
    assert np.sqrt(np.mean(e_f**2)) <= 0.12
    assert np.corrcoef(model["F_meas"][sel], f_meas)[0, 1] >= 0.5


def test_figure30_window(model, lublin):
    w = (model["t"] >= 1680.0) & (model["t"] <= 1800.0)
    e_x = lublin["X_pct"][w] / 100.0 - model["X_meas"][w]
    e_f = lublin["F_t_per_h"][w] / 40.0 - model["F_meas"][w]
    assert np.mean((e_x >= -0.06) & (e_x <= 0.20)) >= 0.95
    assert np.mean((e_f >= -0.25) & (e_f <= 0.20)) >= 0.95


def test_plausibility(model):
    """Step 4: F' in [0, 1]; the pressure-difference reading is a function of the inputs."""
    assert np.all((model["F_meas"] >= 0.0) & (model["F_meas"] <= 1.0))
    assert abs(np.mean(model["P1_meas"] - model["P2_meas"]) - 0.2350) <= 0.001
