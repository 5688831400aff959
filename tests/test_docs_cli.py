"""Every subcommand and option of the command line is documented (issue 21 item 3).

The subcommands and options are read from the argparse parser itself
(``dablib_fmi.cli.build_parser``), so an option added later is checked without editing this
file.  A subcommand is documented where README.md or a docs/*.md page names
``dablib-fmi <command>``; each of its options must appear in a section (the text between two
headings) that names the command, so that ``build --fmi`` is not taken as documented by
``dgen --fmu`` elsewhere.
"""

from __future__ import annotations

import argparse
import re

from conftest import REPO

DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


def cli_options() -> dict[str, list[str]]:
    """Subcommand -> its option strings (long form where there is one; no -h/--help)."""
    from dablib_fmi.cli import build_parser

    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    out = {}
    for name, cmd in sub.choices.items():
        opts = []
        for action in cmd._actions:
            if isinstance(action, argparse._HelpAction) or not action.option_strings:
                continue
            longs = [s for s in action.option_strings if s.startswith("--")]
            opts.append((longs or action.option_strings)[0])
        out[name] = opts
    return out


def sections() -> list[tuple[str, str]]:
    """(file name, text) of every section of the documentation, split at Markdown headings."""
    out = []
    for path in DOCS:
        text = path.read_text(encoding="utf-8")
        for part in re.split(r"^#{1,6} ", text, flags=re.M):
            out.append((path.relative_to(REPO).as_posix(), part))
    return out


def _names(text: str, command: str) -> bool:
    return re.search(rf"dablib-fmi {re.escape(command)}\b", text) is not None


def _has(text: str, option: str) -> bool:
    return re.search(rf"(?<![\w-]){re.escape(option)}(?![\w-])", text) is not None


def test_every_cli_subcommand_and_option_is_documented():
    secs = sections()
    missing = []
    for command, options in cli_options().items():
        where = [text for _, text in secs if _names(text, command)]
        if not where:
            missing.append(f"dablib-fmi {command} (the subcommand itself)")
            continue
        missing += [f"dablib-fmi {command} {opt}" for opt in options
                    if not any(_has(text, opt) for text in where)]
    assert not missing, (
        "not documented in README.md or docs/*.md (in a section that names the subcommand):\n  "
        + "\n  ".join(missing))


def test_the_parser_is_read():
    """The reading above sees what the parser has (interface.md §1: dgen's options)."""
    opts = cli_options()
    assert {"dgen", "plot", "build", "ssp", "benchmark", "hidden", "score"} <= set(opts)
    assert opts["dgen"][:3] == ["--fault", "--mode", "--t-stop"]
    assert "--fmi" in opts["build"] and "--help" not in opts["build"]
