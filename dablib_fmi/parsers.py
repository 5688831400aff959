"""Number parsers shared by the command line, the workbench and the Python API.

Each parser takes the parameter's name, so that a bad value gives a message naming the
parameter and what it accepts (interface.md §1: errors name the parameter).  The functions
raise ``ValueError``; :func:`arg` turns one into an ``argparse`` type, whose error argparse
prints after ``argument NAME:`` and exits with code 2.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import TypeVar

__all__ = ["parse_float", "parse_int", "arg", "number", "integer"]

T = TypeVar("T")


def parse_float(name: str, text: str) -> float:
    """``text`` as a float; ValueError naming ``name`` if it is not a number."""
    try:
        return float(text)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {text!r}") from None


def parse_int(name: str, text: str, minimum: int | None = None) -> int:
    """``text`` as an integer >= ``minimum``; ValueError naming ``name`` otherwise."""
    what = "an integer" if minimum is None else f"an integer >= {minimum}"
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {what}, got {text!r}") from None
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be {what}, got {text!r}")
    return value


def arg(parse: Callable[[str], T]) -> Callable[[str], T]:
    """An ``argparse`` type from a parser that raises ValueError (message kept as it is)."""

    def conv(text: str) -> T:
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return conv


def number(name: str) -> Callable[[str], float]:
    """``argparse`` type of the float option ``name`` (e.g. ``--t-stop``)."""
    return arg(lambda text: parse_float(name, text))


def integer(name: str, minimum: int | None = None) -> Callable[[str], int]:
    """``argparse`` type of the integer option ``name`` with an optional lower bound."""
    return arg(lambda text: parse_int(name, text, minimum))
