"""Generated cases (hypothesis) over every value parser of dablib_fmi.parsers (issue 12).

Each parser is checked both ways: every valid value parses to the right thing, and everything
else raises ValueError naming the parameter.  The valid sets are written out here from the
specification (interface.md §1, §2.1; blocks.md §11, §13.3), independently of the parser code.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from conftest import require

require("hypothesis")

from hypothesis import assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from dablib_fmi import parsers as P  # noqa: E402

settings.register_profile("dablib", max_examples=300, deadline=None)
settings.load_profile("dablib")

SEED_MAX = 2**31 - 1  # interface.md §2.1
MODES = ("abrupt-small", "abrupt-medium", "abrupt-large", "incipient")  # blocks.md §13.3
#: every text the fault parser must accept (interface.md §1: 1..19, f1..f19, none)
FAULT_TEXT = {"none": 0} | {str(n): n for n in range(1, 20)} | {f"f{n}": n for n in range(1, 20)}
FAULT_TEXT |= {f"0{n}": n for n in range(1, 10)} | {f"f0{n}": n for n in range(1, 10)}

numpy_ints = st.sampled_from([np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16,
                              np.uint32, np.uint64])
not_numbers = st.one_of(st.booleans(), st.none(), st.lists(st.integers(), max_size=2),
                        st.just(np.bool_(True)), st.just(object()), st.complex_numbers())


def raises_naming(name: str, fn, *args, **kw) -> str:
    with pytest.raises(ValueError) as err:
        fn(*args, **kw)
    assert name in str(err.value)
    return str(err.value)


def _as_numpy(kind, n: int):
    info = np.iinfo(kind)
    assume(info.min <= n <= info.max)
    return kind(n)


# ---- noise_seed: 0 .. 2^31-1 ----
@given(st.integers(0, SEED_MAX), numpy_ints)
def test_seed_valid(n, kind):
    assert P.parse_seed(n) == n
    assert P.parse_seed(str(n)) == n
    assert P.parse_seed(f"  {n} ") == n
    got = P.parse_seed(_as_numpy(kind, n))
    assert got == n and type(got) is int


@given(st.one_of(st.integers(max_value=-1), st.integers(min_value=SEED_MAX + 1)))
def test_seed_out_of_range(n):
    msg = raises_naming("--noise-seed", P.parse_seed, n, "--noise-seed")
    assert "0..2147483647" in msg
    raises_naming("--first-seed", P.parse_seed, str(n), "--first-seed")


@given(st.one_of(not_numbers, st.floats(), st.text()))
def test_seed_not_an_integer(v):
    if isinstance(v, str):
        assume(not (re.fullmatch(r"[+-]?[0-9]+", v.strip(), re.ASCII)
                    and 0 <= int(v.strip()) <= SEED_MAX))
    raises_naming("noise_seed", P.parse_seed, v)


@given(st.integers())
def test_channel_seed_any_integer(n):
    assert P.parse_channel_seed(n, "seed_CV") == n
    assert P.parse_channel_seed(str(n), "seed_CV") == n


@given(st.one_of(not_numbers, st.floats()))
def test_channel_seed_refuses_non_integers(v):
    raises_naming("seed_X", P.parse_channel_seed, v, "seed_X")


# ---- fault ----
@given(st.sampled_from(sorted(FAULT_TEXT)), st.booleans(), st.sampled_from(["", " ", "\t"]))
def test_fault_text_valid(text, upper, pad):
    assert P.parse_fault(pad + (text.upper() if upper else text) + pad) == FAULT_TEXT[text]


@given(st.integers(0, 19), numpy_ints)
def test_fault_integer_valid(n, kind):
    assert P.parse_fault(n) == n  # 0 = NO FAULT in the Python API (FSel)
    assert P.parse_fault(_as_numpy(kind, n)) == n


@given(st.text())
def test_fault_text_invalid(text):
    assume(text.strip().lower() not in FAULT_TEXT)
    msg = raises_naming("--fault", P.parse_fault, text, "--fault")
    assert "1..19, f1..f19 or none" in msg


@pytest.mark.parametrize("text", ["", ",", "f0", "0", "f²", "f٣", "١", "f 3", "f20", "f-1",
                                  "no fault", "3.0", "ff3"])
def test_fault_text_edges(text):
    raises_naming("--fault", P.parse_fault, text, "--fault")


@given(st.one_of(st.integers(max_value=-1), st.integers(min_value=20), st.floats(),
                 st.booleans()))
def test_fault_number_invalid(v):
    raises_naming("fault", P.parse_fault, v)


# ---- mode ----
@given(st.sampled_from(MODES), st.booleans(), st.integers(1, 4), numpy_ints)
def test_mode_valid(name, upper, n, kind):
    assert P.parse_mode(f" {name.upper() if upper else name} ") == name
    assert P.parse_mode(n) == MODES[n - 1]  # DGen's FType index
    assert P.parse_mode(_as_numpy(kind, n)) == MODES[n - 1]


@given(st.one_of(st.text(), st.integers(), st.floats(), st.booleans()))
def test_mode_invalid(v):
    if isinstance(v, str):
        assume(v.strip().lower() not in MODES)
    if isinstance(v, int) and not isinstance(v, bool):
        assume(not 1 <= v <= 4)
    raises_naming("--modes", P.parse_mode, v, "--modes")


# ---- comma lists (--faults, --modes) ----
@given(st.lists(st.sampled_from(sorted(FAULT_TEXT)), min_size=1, max_size=6))
def test_fault_list_valid(items):
    assert P.parse_list(",".join(items), "--faults", P.parse_fault) == [
        FAULT_TEXT[i] for i in items]
    assert P.parse_list(" , ".join(items), "--faults", P.parse_fault) == [
        FAULT_TEXT[i] for i in items]


@given(st.lists(st.sampled_from(["1", "f2", "none"]), max_size=3), st.integers(0, 3))
def test_fault_list_with_an_empty_item_is_refused(items, where):
    items = list(items)
    items.insert(min(where, len(items)), " ")
    raises_naming("--faults", P.parse_list, ",".join(items), "--faults", P.parse_fault)


@pytest.mark.parametrize("text", ["", ",", " , ", ",,", []])
def test_empty_lists_never_mean_all(text):
    raises_naming("--faults", P.parse_list, text, "--faults", P.parse_fault)
    raises_naming("--modes", P.parse_list, text, "--modes", P.parse_mode)


def test_list_not_given_is_none():
    assert P.parse_list(None, "--faults", P.parse_fault) is None


# ---- times: t_stop in 0 .. 1e6 s, whole output intervals ----
@given(st.integers(0, 10**6), st.sampled_from([int, float, np.float64, np.float32, np.int64,
                                               np.int32, str]))
def test_t_stop_valid(n, kind):
    assume(kind is not np.int32 or n <= 2**31 - 1)
    assume(kind is not np.float32 or float(np.float32(n)) == n)
    got = P.parse_t_stop(kind(n))
    assert got == n and type(got) is float


@given(st.one_of(st.floats(max_value=-1e-300), st.floats(min_value=1e6, exclude_min=True),
                 st.just(math.nan), st.just(math.inf), st.integers(min_value=10**6 + 1),
                 st.booleans(), st.text().filter(  # text that is no decimal literal
                     lambda s: s.strip() == "" or set(s.strip()) - set("0123456789.eE+-"))))
def test_t_stop_invalid(v):
    raises_naming("--t-stop", P.parse_t_stop, v, "--t-stop")


@given(st.integers(0, 10**6 - 1), st.floats(1e-6, 1 - 1e-6))
def test_t_stop_between_rows_is_refused(n, frac):
    msg = raises_naming("t_stop", P.parse_t_stop, n + frac)
    assert "whole number of output intervals" in msg


@given(st.integers(0, 4000), st.sampled_from([0.5, 0.25, 0.01, 0.0025]))
def test_t_stop_whole_output_intervals(k, dt):
    assert P.parse_t_stop(k * dt, interval=dt) == k * dt


@given(st.floats(), st.booleans())
def test_time_with_inf_allowed(v, allow_inf):
    ok = not math.isnan(v) and v >= 0 and (allow_inf or math.isfinite(v))
    if ok:
        assert P.parse_time(v, "fault_end", allow_inf=allow_inf) == v
    else:
        raises_naming("fault_end", P.parse_time, v, "fault_end", allow_inf=allow_inf)


# ---- step size: 1e-5 .. 1 s, dividing the interval ----
DIVISORS = [n for n in range(1, 100001) if 100000 % n == 0] + [400, 800, 3]


@given(st.sampled_from(DIVISORS))
def test_step_size_dividing_one_second(n):
    h = 1.0 / n
    assert P.parse_step_size(h) == h
    assert P.check_step(h, 1.0) == n
    assert P.check_step(np.float64(h), np.int64(1), "DGen's 1 s sample time") == n


@given(st.one_of(st.floats(max_value=1e-5, exclude_max=True), st.floats(min_value=1.0,
                                                                        exclude_min=True),
                 st.just(math.nan), st.booleans(), st.just(1e-300)))
def test_step_size_out_of_range(h):
    msg = raises_naming("step_size", P.parse_step_size, h)
    assert "[1e-05, 1]" in msg
    raises_naming("step_size", P.check_step, h, 1.0)


@given(st.integers(1, 1000))
def test_step_size_not_dividing(n):
    msg = raises_naming("DGen's 1 s sample time", P.check_step, 1.0 / (n + 0.5), 1.0,
                        "DGen's 1 s sample time")
    assert "not an integer multiple" in msg


# ---- solver steps (Engine.do_step) ----
@given(st.integers(0, 10**9))
def test_steps_valid(n):
    assert P.parse_steps(n) == n
    assert P.parse_steps(float(n)) == n
    assert P.parse_steps(np.int64(n)) == n


@given(st.one_of(st.integers(max_value=-1), st.floats().filter(
    lambda x: not (math.isfinite(x) and x >= 0 and x == math.floor(x))), st.booleans(),
    st.text().filter(lambda s: not re.fullmatch(r"[+-]?0*|\+?[0-9]+", s.strip(), re.ASCII))))
def test_steps_invalid(v):
    raises_naming("n_steps", P.parse_steps, v)


# ---- fault direction and strength (FGen, blocks.md §11) ----
@given(st.sampled_from([1, -1]), numpy_ints)
def test_direction_valid(d, kind):
    assert P.parse_direction(d) == d
    if d == 1 or np.iinfo(kind).min < 0:
        assert P.parse_direction(kind(d)) == d


@given(st.one_of(st.integers().filter(lambda n: n not in (1, -1)), st.floats(),
                 st.booleans(), st.just(np.bool_(True))))
def test_direction_invalid(v):
    raises_naming("fault_direction", P.parse_direction, v)


@given(st.floats(0.0, 1.0))
def test_strength_valid(s):
    assert P.parse_strength(s) == s
    assert P.parse_strength(np.float64(s)) == s


@given(st.one_of(st.floats().filter(lambda x: not 0.0 <= x <= 1.0), st.booleans()))
def test_strength_invalid(s):
    raises_naming("fault_strength", P.parse_strength, s)


# ---- Dask scheduler address ----
hosts = st.one_of(st.from_regex(r"[a-z0-9]([a-z0-9.-]{0,20}[a-z0-9])?", fullmatch=True),
                  st.ip_addresses(v=4).map(str))


@given(st.sampled_from(["tcp", "tls", "ws", "wss", "ucx"]), hosts, st.integers(1, 65535))
def test_scheduler_valid(proto, host, port):
    addr = f"{proto}://{host}:{port}"
    assert P.parse_scheduler(addr) == (addr, host, port)


@given(st.text())
def test_scheduler_invalid_text(text):
    assume(not re.fullmatch(r"(tcp|tls|ws|wss|ucx)://[A-Za-z0-9.\[\]:-]+:[0-9]{1,5}",
                            text.strip(), re.ASCII))
    raises_naming("--scheduler", P.parse_scheduler, text)


@pytest.mark.parametrize("addr, message", [
    ("inproc://abc", "in-process Dask address"), ("inproc://192.168.1.1/1/2", "in-process"),
    ("tcp://host", "port 1..65535"), ("tcp://host:0", "port 1..65535"),
    ("tcp://host:65536", "port 1..65535"), ("localhost:8786", "tcp://HOST:8786"),
    ("tcp://:8786", "tcp://HOST:8786"), ("tcp://a b:1", "tcp://HOST:8786"),
])
def test_scheduler_edges(addr, message):
    assert message in raises_naming("--scheduler", P.parse_scheduler, addr)


# ---- memory estimate ----
@given(st.integers(1, 10**9), st.integers(1, 64))
def test_memory_limit(rows, cols):
    if rows * cols * 8 <= 2**30:
        P.check_memory(rows, cols, "t_stop")
    else:
        assert "1 GiB" in raises_naming("t_stop", P.check_memory, rows, cols, "t_stop")
