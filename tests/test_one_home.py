"""One home per fact (issue 21 item 5): one argument order, one list of sources, one "never"."""

from __future__ import annotations

import inspect

import pytest

from dablib_fmi import parsers
from dablib_fmi.workbench import plans


def test_parsers_take_value_then_name():
    """Every ``parse_*`` of dablib_fmi.parsers (and plans.check_t_stop, built on them) takes
    the value first and the parameter's name second."""
    funcs = [getattr(parsers, n) for n in parsers.__all__ if n.startswith("parse_")]
    funcs.append(plans.check_t_stop)
    assert len(funcs) >= 14
    for fn in funcs:
        params = list(inspect.signature(fn).parameters)
        assert params[0] != "name" and params[1] == "name", (fn.__name__, params)


def test_parse_int_and_float_value_first():
    assert parsers.parse_int("7", "--runs", 1) == 7
    assert parsers.parse_float("2.5", "--t-on") == 2.5
    with pytest.raises(ValueError, match=r"^--runs must be an integer >= 1, got '0'$"):
        parsers.parse_int("0", "--runs", 1)
    with pytest.raises(ValueError, match=r"^--t-on must be a number, got 'x'$"):
        parsers.parse_float("x", "--t-on")
    assert plans.check_t_stop(60, "--t-stop", 0.0025) == 60.0
