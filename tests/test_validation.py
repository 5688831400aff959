"""Bad input gives a ValueError naming the parameter and the allowed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dablib_fmi import Engine, FaultSchedule, Inputs, act, dgen, procact


@pytest.mark.parametrize("kwargs, message", [
    (dict(fault=20), "fault must be 1..19, f1..f19 or none"),
    (dict(fault=-1), "fault must be 1..19, f1..f19 or none"),
    (dict(fault=2.5), "fault must be 1..19, f1..f19 or none"),
    (dict(fault=2, strength=1.5), "fault_strength must be in [0, 1]"),
    (dict(fault=2, strength=-0.1), "fault_strength must be in [0, 1]"),
    (dict(fault=2, strength=math.nan), "fault_strength must be in [0, 1]"),
    (dict(fault=2, direction=0), "fault_direction must be +1 or -1"),
    (dict(fault=2, start=-1.0), "fault_start must be a finite number >= 0"),
    (dict(fault=2, start=math.nan), "fault_start must be a finite number >= 0"),
    (dict(fault=2, end=math.nan), "fault_end must be a number >= 0"),
    (dict(fault=2, development_time=-3.0), "fault_development_time must be"),
])
def test_fault_schedule(kwargs, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")
                       .replace("+", r"\+")):
        FaultSchedule(**kwargs)


def test_invalid_scenario_names_allowed_modes():
    with pytest.raises(ValueError, match="allowed modes for f15: abrupt-large"):
        dgen(15, "incipient")
    with pytest.raises(ValueError, match="fault must be 1..19, f1..f19 or none"):
        dgen("f0x", "incipient")


@pytest.mark.parametrize("t_stop", [-1.0, math.nan, math.inf])
def test_t_stop(t_stop):
    with pytest.raises(ValueError, match="t_stop must be"):
        dgen(13, "incipient", t_stop=t_stop)


@pytest.mark.parametrize("h, message", [
    (0.003, "is not an integer multiple of step_size"),
    (0.0, "step_size must be a number in"),
    (-0.0025, "step_size must be a number in"),
    (math.nan, "step_size must be a number in"),
])
def test_step_size(h, message):
    with pytest.raises(ValueError, match=message):
        dgen(13, "incipient", t_stop=2.0, step_size=h)


def test_other_step_sizes_that_divide_one_second():
    r = dgen(13, "incipient", t_stop=3.0, step_size=0.005)
    assert np.array_equal(r["t"], [0.0, 1.0, 2.0, 3.0])


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nonfinite_inputs(bad):
    with pytest.raises(ValueError, match="input CV contains NaN or inf"):
        Inputs(t=[0.0, 1.0], CV=[0.5, bad])
    eng = Engine("Act")
    with pytest.raises(ValueError, match="input P1 must be finite"):
        eng.set_inputs(P1=bad)
    with pytest.raises(ValueError, match=r"input f\[1\] must be finite"):
        eng.set_inputs(f=[bad] + [0.0] * 18)


def test_input_time_axis():
    with pytest.raises(ValueError, match="strictly increasing"):
        Inputs(t=[0.0, 2.0, 1.0], CV=[0.5, 0.5, 0.5])
    with pytest.raises(ValueError, match="must start at or before 0"):
        Inputs(t=[1.0, 2.0], CV=[0.5, 0.5])
    with pytest.raises(ValueError, match="length of t"):
        Inputs(t=[0.0, 1.0], CV=[0.5, 0.5, 0.5])


def test_block_and_solver_names():
    with pytest.raises(ValueError, match="solver must be one of ode4, ode5"):
        act(Inputs(CV=0.5), 1.0, solver="rk45")
    with pytest.raises(ValueError, match="block must be one of Act, ExtAct, ProcAct"):
        Engine("Valve")


@pytest.mark.parametrize("fault", [7, 16, 17, 18, 19])
def test_procact_refuses_faults_it_does_not_model(fault):
    with pytest.raises(ValueError, match=f"fault f{fault} is not modelled by ProcAct"):
        procact(Inputs(CV=0.5), 1.0, FaultSchedule(fault, 0.5, 0.0))


def test_noise_seed():
    with pytest.raises(ValueError, match=r"noise_seed must be an integer in 0..2147483647"):
        dgen(13, "incipient", t_stop=1.0, noise_seed=-4)
    with pytest.raises(ValueError, match="unknown noise channel 'Q'"):
        act(Inputs(CV=0.5), 1.0, seeds={"Q": 1})
