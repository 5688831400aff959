"""Mutants of the guard, round 2 (issue 21 item 6), and the tests that kill them.

Not collected by pytest; run it as a script, like tests/mutation_check.py, whose machinery it
uses (a temporary copy of the work tree per mutant, the old text must occur exactly once, the
killing tests first pass on an unmutated copy, interpreted by default)::

    DABLIB_SHARED_DATA=/path/to/data python tests/mutation_guard2.py [-k TEXT] [--markdown T.md]

Each entry: (class: description, exact old text, new text, killing test node ids).  The
classes are those of issue 21 item 6; tests/README.md has the result table.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mutation_check as mc  # noqa: E402

G = "tests/test_guard_model.py::"
P = "tests/test_guard_picalc.py::"
F = "tests/test_guard_fmi.py::"
W = "tests/test_guard_workbench.py::"

MODEL = [
    # ---- fault values outside their nominal range ----
    ("clamp: f5 widened to -1..1", "0.05 * clip(f5, 0.0, 1.0)", "0.05 * clip(f5, -1.0, 1.0)",
     [G + "test_f5_is_clipped_to_0_1"]),
    ("clamp: f5 widened to 0..2", "0.05 * clip(f5, 0.0, 1.0)", "0.05 * clip(f5, 0.0, 2.0)",
     [G + "test_f5_is_clipped_to_0_1"]),
    ("clamp: f11 widened to -1..1", "1.0 * clip(f11, 0.0, 1.0)", "1.0 * clip(f11, -1.0, 1.0)",
     [G + "test_f11_is_clipped_to_0_1", G + "test_negative_external_faults_are_clipped_away"]),
    ("clamp: f11 widened to 0..2", "1.0 * clip(f11, 0.0, 1.0)", "1.0 * clip(f11, 0.0, 2.0)",
     [G + "test_f11_is_clipped_to_0_1"]),
    ("clamp: f13 narrowed to 0..1", "1.25 * clip(f13, -1.0, 1.0)", "1.25 * clip(f13, 0.0, 1.0)",
     [G + "test_f13_is_clipped_to_minus1_1"]),
    ("clamp: f13 widened to -2..2", "1.25 * clip(f13, -1.0, 1.0)", "1.25 * clip(f13, -2.0, 2.0)",
     [G + "test_f13_is_clipped_to_minus1_1"]),
    ("clamp: f14 narrowed to 0..1", "1.0 * clip(f14, -1.0, 1.0)", "1.0 * clip(f14, 0.0, 1.0)",
     [G + "test_f14_is_clipped_to_minus1_1", G + "test_negative_external_faults_are_clipped_away"]),
    ("clamp: f14 widened to -2..2", "1.0 * clip(f14, -1.0, 1.0)", "1.0 * clip(f14, -2.0, 2.0)",
     [G + "test_f14_is_clipped_to_minus1_1"]),
    ("clamp: f16 widened to -1..1", "1.0 * clip(f16, 0.0, 1.0)", "1.0 * clip(f16, -1.0, 1.0)",
     [G + "test_f16_is_clipped_to_0_1", G + "test_negative_external_faults_are_clipped_away"]),
    ("clamp: f16 widened to 0..2", "1.0 * clip(f16, 0.0, 1.0)", "1.0 * clip(f16, 0.0, 2.0)",
     [G + "test_f16_is_clipped_to_0_1"]),
    # ---- lookup tables (§6.8 rule 6) and the table source ----
    ("lookup: u < 0 takes the left segment at a breakpoint", "u >= tab[0, i + 1]",
     "u > tab[0, i + 1]", [G + "test_ep_table_breakpoints_are_exact"]),
    ("lookup: u >= 0 takes the right segment at a breakpoint", "u > tab[0, i + 1]:",
     "u >= tab[0, i + 1]:", [G + "test_lookup_segment_choice_and_extrapolation"]),
    ("lookup: form y_i + (u - x_i)*dy/dx", "return tab[1, i] + tab[2, i] * (u - tab[0, i])",
     "return tab[1, i] + (u - tab[0, i]) * (tab[1, i + 1] - tab[1, i]) / "
     "(tab[0, i + 1] - tab[0, i])", [G + "test_ep_table_interpolation_form"]),
    ("lookup: held (no extrapolation) past the last breakpoint",
     "while i < last and u > tab[0, i + 1]:", "while i < last + 1 and u > tab[0, i + 1]:",
     [G + "test_lookup_segment_choice_and_extrapolation"]),
    ("table source: held past the last sample", "                i = n - 2\n",
     "                i = n - 2\n                t = src_t[n - 1]\n",
     [G + "test_table_source_interpolates_and_extrapolates_linearly"]),
    ("table source: form (1 - lam)*u_i + lam*u_{i+1}",
     "out5[j] = src_u[i, j] + lam * (src_u[i + 1, j] - src_u[i, j])",
     "out5[j] = (1.0 - lam) * src_u[i, j] + lam * src_u[i + 1, j]",
     [G + "test_table_source_interpolation_form"]),
    # ---- ExtAct measurement order ----
    ("ExtAct: Pz' before the f16 drop", "y[O_PZM] = supply_measurement(Pzf)",
     "y[O_PZM] = supply_measurement(Pz)", [G + "test_extact_pz_meas_is_after_the_f16_drop"]),
    # ---- derived channel seeds ----
    ("seeds: SeedSequence words offset by one",
     "generate_state(len(out), np.uint32)\n        out = {name: int(w) for name, w in zip(",
     "generate_state(len(out) + 1, np.uint32)[1:]\n        out = {name: int(w) for name, w in "
     "zip(", [G + "test_derived_channel_seeds_are_pinned"]),
    ("seeds: SeedSequence with uint64 words folded",
     "generate_state(len(out), np.uint32)\n",
     "generate_state(len(out), np.uint64) % (1 << 32)\n",
     [G + "test_derived_channel_seeds_are_pinned"]),
    # ---- ByVal Km at small openings ----
    ("ByVal Km: first entry 0.45 -> 0.5",
     "_BV_KM = table(_BV_X, [0.45, 0.5,", "_BV_KM = table(_BV_X, [0.5, 0.5,",
     [G + "test_bypass_km_table_when_choked"]),
    ("ByVal Km: second entry 0.5 -> 0.45",
     "_BV_KM = table(_BV_X, [0.45, 0.5,", "_BV_KM = table(_BV_X, [0.45, 0.45,",
     [G + "test_bypass_km_table_when_choked"]),
    # ---- defaults and inputs ----
    ("default: ProcTran seed 546547567568 -> 546547567567",
     "DEFAULT_SEED = 546547567568", "DEFAULT_SEED = 546547567567",
     [G + "test_proctran_default_seed_is_the_mask_default"]),
    ("Engine.set_inputs ignores Pz", '("T1", T1),\n' + ' ' * 43 + '("Pz", Pz))',
     '("T1", T1))', [G + "test_set_inputs_takes_a_changed_pz"]),
    ("output interval: n < 1 check dropped, rounding up",
     "    n = round(dt / h)\n    if n < 1 or", "    n = max(1, round(dt / h))\n    if n < 1 and",
     [G + "test_output_interval_shorter_than_the_step_is_refused"]),
]

MUTATIONS = MODEL


def main(argv: list[str] | None = None) -> int:
    mc.MUTATIONS[:] = MUTATIONS
    return mc.main(argv)


if __name__ == "__main__":
    sys.exit(main())
