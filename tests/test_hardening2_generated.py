"""Issue 19 class 7, generated: whatever a run or decision CSV holds, ``score`` gives a score or
a ValueError naming the file, never another exception (hypothesis; the named cases are in
test_hardening2_workbench.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import require

require("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from test_hardening2_workbench import _labelled_run, bounded  # noqa: E402
from test_workbench import write_csv  # noqa: E402

from dablib_fmi.workbench.scoring import score_run  # noqa: E402

pytestmark = [pytest.mark.workbench, pytest.mark.requires("jsonschema")]  # workbench files

_CELLS = st.one_of(st.sampled_from(["0", "1", "13.0", "-1", "nan", "inf", "", "x", "1e400",
                                    "7" * 500, str(2**70), "0x10", "١", " 2 ", "1,2"]),
                   st.text(max_size=6))


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(column=st.sampled_from(["t", "f", "fault", "seed", "run_id", "scenario_id", "mode"]),
       row=st.integers(0, 4), cell=_CELLS, where=st.sampled_from(["run", "decisions"]))
def test_generated_cells_give_a_score_or_a_named_error(tmp_path, column, row, cell, where):
    import tempfile

    folder = Path(tempfile.mkdtemp(dir=tmp_path))
    run, dec = folder / "r.csv", folder / "d.csv"
    _labelled_run(run, n=5)
    t = np.arange(5) * 1.0
    write_csv(dec, {"t": t, "DD": 0 * t, "PID": 0 * t, "CID": 0 * t, "FFID": 0 * t,
                    **{f"f{i}": 0 * t for i in range(1, 20)}})
    target = run if where == "run" else dec
    lines = target.read_text().splitlines()
    header = lines[0].split(",")
    if column in header:
        i = header.index(column)
        cells = lines[row + 1].split(",")
        cells[i] = cell.replace("\n", " ").replace("\r", " ").replace('"', "'")
        lines[row + 1] = ",".join(cells)
        target.write_text("\n".join(lines) + "\n")
    try:
        with bounded(20):
            score_run(run, dec, t_on=0, t_hor=4)
    except ValueError as exc:
        assert str(exc)
