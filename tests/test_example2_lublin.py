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


# --------------------------------------------------------------------------------------------
# Thresholds that separate a faithful model from the trivial one (issue 9 item 3).
#
# The spec's thresholds above are "suggested" and pass a two-line fake model:
#     X' = CV(t - 1 s),   F' = 1.5375 - 1.7771 * X'           (examples.md §2 step 3, baselines)
# which gives, over t in [30, 3599] s, RMS(e_X) 0.0418, corr_X 0.770, RMS(e_F) 0.0812,
# corr_F 0.714, 99th pct |e_X| 0.142 and 97.5 % of e_F in the Figure 30 band.
# The faithful model (this package, noise off, ode4) measured once when these thresholds were
# set: RMS(e_X) 0.0197, corr_X 0.904, p99|e_X| 0.056, RMS(e_F) 0.0518, corr_F 0.832,
# p99|e_F| 0.136, 100 % / 100 % in the window bands.
#
# Rule: each error figure of the faithful model may grow by 25 % (RMS, 99th percentile and
# 1 - corr are the error sizes), rounded outward to two significant digits; the window share
# may lose two of its 121 samples (>= 0.98).  So:
#     RMS_X  <= 1.25 * 0.0197 = 0.0246 -> 0.025        (fake 0.042 fails)
#     corr_X >= 1 - 1.25 * 0.096 = 0.880 -> 0.88       (fake 0.770 fails)
#     p99_X  <= 1.25 * 0.056 = 0.070                   (fake 0.142 fails)
#     RMS_F  <= 1.25 * 0.0518 = 0.0647 -> 0.065        (fake 0.081 fails)
#     corr_F >= 1 - 1.25 * 0.168 = 0.790 -> 0.79       (fake 0.714 fails)
#     p99_F  <= 1.25 * 0.136 = 0.170 -> 0.17           (fake 0.269 fails)
#     window e_F share in [-0.25, +0.20] >= 0.98       (fake 0.975 fails)
# The window e_X share cannot separate them (the fake model scores 100 %), so it keeps the
# spec's >= 0.95.  Means are not discriminating either (both within the spec's ranges).
# --------------------------------------------------------------------------------------------

#: metric -> (upper or lower bound, "le" / "ge") derived as explained above
FAITHFUL_BOUNDS: dict[str, tuple[float, str]] = {
    "rms_x": (0.025, "le"), "corr_x": (0.88, "ge"), "p99_x": (0.070, "le"),
    "rms_f": (0.065, "le"), "corr_f": (0.79, "ge"), "p99_f": (0.17, "le"),
    "win_f": (0.98, "ge"), "win_x": (0.95, "ge"),
}


def _figures(t: np.ndarray, x_mod: np.ndarray, f_mod: np.ndarray, lublin) -> dict[str, float]:
    """Error figures of examples.md §2 step 3 for model outputs X', F' (normalised, 0-1)
    sampled at the data instants t [s]: over t in [30, 3599] s and the 1680-1800 s window."""
    x_meas, f_meas = lublin["X_pct"] / 100.0, lublin["F_t_per_h"] / 40.0
    s = t >= 30.0
    e_x, e_f = x_meas[s] - x_mod[s], f_meas[s] - f_mod[s]
    w = (t >= 1680.0) & (t <= 1800.0)
    we_x, we_f = x_meas[w] - x_mod[w], f_meas[w] - f_mod[w]
    return {
        "rms_x": float(np.sqrt(np.mean(e_x**2))),
        "corr_x": float(np.corrcoef(x_mod[s], x_meas[s])[0, 1]),
        "p99_x": float(np.percentile(np.abs(e_x), 99)),
        "rms_f": float(np.sqrt(np.mean(e_f**2))),
        "corr_f": float(np.corrcoef(f_mod[s], f_meas[s])[0, 1]),
        "p99_f": float(np.percentile(np.abs(e_f), 99)),
        "win_x": float(np.mean((we_x >= -0.06) & (we_x <= 0.20))),
        "win_f": float(np.mean((we_f >= -0.25) & (we_f <= 0.20))),
    }


def _failed(figures: dict[str, float]) -> set[str]:
    """The FAITHFUL_BOUNDS metrics that ``figures`` do not meet."""
    bad = set()
    for name, (bound, kind) in FAITHFUL_BOUNDS.items():
        ok = figures[name] <= bound if kind == "le" else figures[name] >= bound
        if not ok:
            bad.add(name)
    return bad


def _trivial_model(lublin) -> tuple[np.ndarray, np.ndarray]:
    """X' = CV(t - 1 s) (first sample held), F' = 1.5375 - 1.7771 X' (examples.md §2 step 3)."""
    cv = lublin["CV_pct"] / 100.0
    x = np.concatenate(([cv[0]], cv[:-1]))
    return x, 1.5375 - 1.7771 * x


def test_trivial_baseline_figures(lublin):
    """The fake model's figures, computed from the plant data, are the ones quoted in
    examples.md §2 step 3 (RMS_X 0.042, corr 0.77; RMS_F 0.07-0.08, corr 0.71)."""
    fig = _figures(lublin["t_s"], *_trivial_model(lublin), lublin)
    assert fig["rms_x"] == pytest.approx(0.042, abs=5e-4)
    assert fig["corr_x"] == pytest.approx(0.77, abs=5e-3)
    assert 0.07 <= fig["rms_f"] <= 0.085
    assert fig["corr_f"] == pytest.approx(0.71, abs=5e-3)


def test_trivial_model_fails_faithful_thresholds(lublin):
    """Every discriminating threshold rejects the two-line fake model."""
    fig = _figures(lublin["t_s"], *_trivial_model(lublin), lublin)
    assert _failed(fig) == {"rms_x", "corr_x", "p99_x", "rms_f", "corr_f", "p99_f", "win_f"}


def test_model_meets_faithful_thresholds(model, lublin):
    """The model passes every threshold derived from its faithful figures."""
    assert np.array_equal(model["t"], lublin["t_s"])
    fig = _figures(model["t"], model["X_meas"], model["F_meas"], lublin)
    assert _failed(fig) == set(), fig


def test_plausibility(model):
    """Step 4: F' in [0, 1]; the pressure-difference reading is a function of the inputs."""
    assert np.all((model["F_meas"] >= 0.0) & (model["F_meas"] <= 1.0))
    assert abs(np.mean(model["P1_meas"] - model["P2_meas"]) - 0.2350) <= 0.001
