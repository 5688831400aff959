"""Every code block of the documentation (README.md, docs/*.md) is run or listed as not runnable.

Blocks in ```python, ```sh or ```bash are code; ```text and ```toml are not.  Where each one is
run:

* ```sh and ```python blocks of docs/fmu.md and README.md: tests/test_fmu.py
  (test_docs_shell_commands_run, test_docs_python_examples_run), in a folder with the built FMUs;
* the README's Python block: here (test_readme_python_block_runs);
* the rest: :data:`NOT_RUNNABLE`, each with the reason and the test that covers its content.

A new block that is neither run nor listed fails :func:`test_every_doc_block_is_run_or_listed`.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from conftest import REPO, require

DOCS = ["README.md", *sorted(str(p.relative_to(REPO)) for p in (REPO / "docs").glob("*.md"))]
CODE = ("python", "sh", "bash")

#: (file, a text the block contains) -> why it is not run, and what covers it instead
NOT_RUNNABLE = {
    ("README.md", "python3 -m venv .venv"):
        "Quick start: creates a venv and installs from the network; command 2 is CI itself "
        "(.ci/run, checked identical in test_readme_test_command_is_ci)",
    ("docs/fmu.md", "python build_fmu.py --out dist"):
        "the build itself: conftest.py fmu_dist runs build_fmu.py --out DIR once per session",
    ("docs/example4.md", "dablib-fmi ssp --fault f7 --mode abrupt-medium"):
        "needs the built FMUs in dist/; the same command (with --start and --fmus) is run in "
        "test_ssp_faults.py::f7_ssp and its result by both masters",
    ("docs/fmu.md", "dablib-fmi build --fmi 3"):
        "the FMI 3.0 build itself: tests/test_fmi3.py fixture fmi3_dist runs build_fmu.py "
        "--fmi 3 --out DIR",
    ("docs/fmu.md", "fmpy simulate dist/fmi3/"):
        "needs dist/fmi3/: run by tests/test_fmi3.py::test_docs_fmi3_commands_run",
    ("docs/workbench.md", "dask scheduler --port 8786"):
        "needs scheduler and worker hosts and runs until stopped; a loopback scheduler with two "
        "workers is tested in test_workbench.py::test_consistency_dask_cluster_*",
    ("docs/workbench.md", "python examples/reference_detector.py --out work/"):
        "its by-hand part has a placeholder step (writing decision files); the script is run in "
        "test_workbench.py::test_reference_detector_example_end_to_end",
    ("docs/workbench.md", "from dablib_fmi.workbench import manifest, plans, runs, scoring"):
        "an API overview with placeholders ([...FaultSchedule...], run.parquet); the calls are "
        "tested in test_workbench.py",
}

#: run in tests/test_fmu.py (file -> languages)
RUN_BY_TEST_FMU = {"docs/fmu.md": ("sh", "python"), "README.md": ("sh",)}
#: run here
RUN_HERE = {("README.md", "from dablib_fmi import dgen, act, Inputs, FaultSchedule")}


def doc_blocks() -> list[tuple[str, str, str]]:
    """(file, language, text) of every fenced code block in the documentation."""
    out = []
    for name in DOCS:
        text = (REPO / name).read_text(encoding="utf-8")
        for lang, body in re.findall(r"^```(\w*)\n(.*?)^```", text, flags=re.S | re.M):
            out.append((name, lang, body))
    return out


def _listed(name: str, body: str, table) -> list:
    return [key for key in table if key[0] == name and key[1] in body]


def test_every_doc_block_is_run_or_listed():
    blocks = [b for b in doc_blocks() if b[1] in CODE]
    assert len(blocks) >= 15  # README 3, fmu.md 10, workbench.md 3 when this was written
    unaccounted = []
    for name, lang, body in blocks:
        where = len(_listed(name, body, NOT_RUNNABLE)) + len(_listed(name, body, RUN_HERE))
        if lang in RUN_BY_TEST_FMU.get(name, ()) and not _listed(name, body, NOT_RUNNABLE):
            where += 1
        if where != 1:
            unaccounted.append(f"{name} ```{lang} ({where} places): {body.splitlines()[0]}")
    assert not unaccounted, "\n".join(unaccounted)


def test_no_stale_entries():
    """Every listed block still exists (an edited doc updates this list)."""
    blocks = [(n, b) for n, lang, b in doc_blocks() if lang in CODE]
    for key in [*NOT_RUNNABLE, *RUN_HERE]:
        assert any(n == key[0] and key[1] in b for n, b in blocks), key


def test_only_known_languages():
    """A block in another language is not code we run; name the languages we know."""
    langs = {lang for _, lang, _ in doc_blocks()}
    assert langs <= {*CODE, "text", "toml"}, langs


def test_readme_test_command_is_ci():
    """README Quick start command 2 is the command .ci/run runs, character for character."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8")
    (cmd,) = [ln for ln in readme.splitlines() if ln.startswith("python3 -m venv")
              and "pytest" in ln]
    assert cmd in ci.splitlines()


def test_readme_python_block_runs():
    require("pandas")  # res.to_dataframe()
    ((name, _, body),) = [b for b in doc_blocks() if b[0] == "README.md" and b[1] == "python"]
    namespace: dict = {}
    exec(compile(body, f"{name}:python", "exec"), namespace)  # noqa: S102 - our own docs
    res, run = namespace["res"], namespace["run"]
    assert res["t"][-1] == pytest.approx(2400.0)  # Step I f13 incipient horizon
    assert run["t"][-1] == pytest.approx(50.0)
    assert list(namespace["df"].columns)[:1] == ["t"]


def test_doc_paths_exist():
    assert all(Path(REPO / n).is_file() for n in DOCS)
