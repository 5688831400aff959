"""Every message an FMU logs is valid UTF-8 text (dablib_fmi.fmi.logic ``printable``).

pythonfmu and pythonfmu3 encode each message strictly as UTF-8 for the host.  A message with a
path decoded with surrogates (a folder name that is not UTF-8; any non-ASCII one where the
interpreter's file system encoding was ASCII: an FMU under ``env -i`` in a folder "venv ä")
made that encode return NULL: pythonfmu's log then crashed the FMI 2.0 host (SIGSEGV in
``PySlaveInstance::clearLogBuffer``), and the FMI 3.0 call failed.  The native-host side of the
case is tests/test_native_layer.py (``test_strict_host_runs_without_numba``, the venv "venv ä").
"""

from __future__ import annotations

import os

from conftest import missing, require

from dablib_fmi.fmi.logic import SlaveLogic, printable

if missing("hypothesis") is None:  # the generated cases (the test extra)
    from hypothesis import given
    from hypothesis import strategies as st

    @given(st.text())
    def test_valid_text_is_passed_unchanged(text):
        assert printable(text) is text

    @given(st.binary())
    def test_a_decoded_file_name_becomes_its_utf8_reading(raw):
        """os.fsdecode of any bytes (surrogateescape): the bytes read as UTF-8, U+FFFD for
        what is not, and always encodable."""
        name = raw.decode("utf-8", "surrogateescape")  # what os.fsdecode gives in UTF-8 mode
        got = printable(name)
        assert got == raw.decode("utf-8", "replace")
        got.encode("utf-8")  # no UnicodeEncodeError

    @given(st.text(st.characters(min_codepoint=0, max_codepoint=0x10FFFF, categories=None,
                                 exclude_categories=())))
    def test_any_text_with_surrogates_becomes_encodable(text):
        got = printable(text)
        got.encode("utf-8")
        assert len(got) <= len(text)
else:
    def test_generated_cases():
        require("hypothesis")  # skips, naming it


def test_the_named_cases():
    assert printable("venv \udcc3\udca4") == "venv ä"  # an ASCII-decoded UTF-8 path
    assert printable(os.fsdecode(b"M\xfcller")) == "M\ufffdller"  # Latin-1, not UTF-8
    assert printable("lone \ud800 surrogate") == "lone ? surrogate".replace("?", "\ufffd")


class _Recorder:
    """Stands for the FMI library's slave base class (pythonfmu's Fmi2Slave.log)."""

    def log(self, msg, *args, **kwargs):
        self.logged = (msg, args, kwargs)


class _Probe(SlaveLogic, _Recorder):
    """SlaveLogic in front of the FMI library, as dablib_fmi.fmi.slave combines them."""


def test_slave_log_hands_the_library_printable_text_only():
    probe = object.__new__(_Probe)  # the log path alone, no model
    probe.log("ACT: install it with `/tmp/venv \udcc3\udca4/bin/python3 -m pip`", 1, "cat")
    assert probe.logged == ("ACT: install it with `/tmp/venv ä/bin/python3 -m pip`", (1, "cat"),
                            {})
    probe.log("ACT: plain", status=2)
    assert probe.logged == ("ACT: plain", (), {"status": 2})
