"""Mutants of the guard, round 2 (issue 21 item 6), and the tests that kill them.

Not collected by pytest; run it as a script, like tests/mutation_check.py, whose machinery it
uses (a temporary copy of the work tree per mutant, the old text must occur exactly once, the
killing tests first pass on an unmutated copy, interpreted by default)::

    DABLIB_SHARED_DATA=/path/to/data python tests/mutation_guard2.py [-k TEXT] [--markdown T.md]

Each entry: (class: description, exact old text, new text, killing test node ids).  The
classes are those of issue 21 item 6; tests/mutation_guard2.md has the result table.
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
    ("lookup: u = 0 handled as u < 0", "    if u >= 0.0:\n        while i < last",
     "    if u > 0.0:\n        while i < last",
     [G + "test_lookup_at_a_zero_breakpoint_takes_the_left_segment"]),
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
    ("seeds: words given to the channels in reverse order (values keep their order)",
     "out = {name: int(w) for name, w in zip(_CHANNELS, words)}",
     "out = {name: int(w) for name, w in zip(_CHANNELS[::-1], words)}",
     [G + "test_derived_seeds_drive_their_channels"]),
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

C = "tests/test_guard_cordgen.py::"
_RM = ("            rm = _sdiv(i_c, _elapsed(t_hor_out, t_on_out, t_k))\n"
       "            i_c += w * cid_list[k]\n")
_RM_SWAPPED = ("            i_c += w * cid_list[k]\n"
               "            rm = _sdiv(i_c, _elapsed(t_hor_out, t_on_out, t_k))\n")
PICALC = [
    ("PICalc r_mi: integral advanced before the division", _RM, _RM_SWAPPED,
     [P + "test_h_running_values", P + "test_h_final_value"]),
    ("PICalc t_to: captured outside the benchmark zone",
     "if bz and fp_prev is True and not fp:", "if fp_prev is True and not fp:",
     [P + "test_t_to_is_captured_only_inside_the_zone"]),
    ("PICalc t_drt/t_irt: measured from t_from",
     "self.R = t_k - t_to if _known(t_to) else _UNKNOWN",
     "self.R = t_k - t_from if _known(t_to) else _UNKNOWN", [P + "test_h_final_value"]),
    ("PICalc r_fd/r_fi: post-fault time left out of D",
     "d = _elapsed(t_hor_out, t_to, t_k) + _elapsed(t_from, t_on_out, t_k)",
     "d = _elapsed(t_from, t_on_out, t_k)", [P + "test_h_final_value"]),
    ("PICalc r_td/r_ti: C up to now even after t_to",
     "c = _elapsed(t_to, t_from, t_k)", "c = _elapsed(-1.0, t_from, t_k)",
     [P + "test_h_final_value"]),
    ("PICalc I_F: all of BZ instead of BZ-Fault-Free", "if bzff and x:", "if (bzf or bzff) and x:",
     [P + "test_h_final_value"]),
    ("PICalc r_mi: denominator from t_from", "rm = _sdiv(i_c, _elapsed(t_hor_out, t_on_out,",
     "rm = _sdiv(i_c, _elapsed(t_hor_out, t_from,", [P + "test_h_final_value"]),
    ("PICalc dacc: FFID not counted",
     "count = np.count_nonzero(f_a >= _THRESHOLD, axis=1) + (ffid_a >= _THRESHOLD)",
     "count = np.count_nonzero(f_a >= _THRESHOLD, axis=1) + 0", [P + "test_h_running_values"]),
    ("PICalc dacc: f_i > 0.5 instead of >= 0.5",
     "count = np.count_nonzero(f_a >= _THRESHOLD, axis=1)",
     "count = np.count_nonzero(f_a > _THRESHOLD, axis=1)", [P + "test_h_final_value"]),
    ("PICalc fs_d: the previous sample's fs",
     "values[k, 0:5] = det.step(x_d[k], bz, bzf, t_k, fs_k, *zone)",
     "values[k, 0:5] = det.step(x_d[k], bz, bzf, t_k, fs_list[k - 1], *zone)",
     [P + "test_h_final_value"]),
    ("PICalc t_dt: any rising edge in BZ", "if bzf and rise:", "if (bzf or enable) and rise:",
     [P + "test_h_final_value"]),
]

CORDGEN = [
    ("CorDGen: switch at the grid point before the end",
     "k = math.ceil(a.end / h - 1e-9)", "k = math.floor(a.end / h + 1e-9)",
     [C + "test_segment_boundary_is_at_or_after_the_end",
      C + "test_f_column_follows_each_profile_until_its_end"]),
    ("CorDGen as wired: f column of the first fault only",
     'data["f"] = [sum(s.value(t) for s in faults) for t in data["t"]]',
     'data["f"] = [faults[0].value(t) for t in data["t"]]',
     [C + "test_as_wired_f_column_is_every_profile_and_the_actuator_sees_no_fault"]),
]

WORKBENCH = [
    ("answer key: zone t_hor = t_stop",
     '"zone": {"benchmark": "Other", "t_on": sc.t_on, "t_hor": sc.t_hor}})',
     '"zone": {"benchmark": "Other", "t_on": sc.t_on, "t_hor": sc.t_stop}})',
     [W + "test_answer_key_zone_keeps_the_scenarios_t_hor"]),
    ("scenario file: t_hor always t_stop", 't_hor = _num(where, "t_hor", d.get("t_hor", t_stop))',
     't_hor = _num(where, "t_hor", t_stop)',
     [W + "test_parse_scenarios_defaults_t_hor_to_t_stop_and_keeps_a_given_one"]),
    ("resume: size checked, hash not",
     ' or sha256_file(p) != f[\n                "sha256"]:', ":",
     [W + "test_resume_regenerates_a_corrupt_file_of_the_right_size"]),
    ("manifest: complete at the end whatever is missing",
     '"complete" if (final and all_done) else "incomplete"',
     '"complete" if final else "incomplete"',
     [W + "test_manifest_is_complete_only_with_every_planned_run"]),
    ("seed bound: --first-seed + --runs off by one", "if first_seed + runs - 1 > SEED_MAX:",
     "if first_seed + runs > SEED_MAX:", [W + "test_seed_range_upper_bound_is_inclusive"]),
    ("seed bound: parse_seed refuses 2^31-1", "not 0 <= v <= SEED_MAX",
     "not 0 <= v < SEED_MAX", [W + "test_seed_range_upper_bound_is_inclusive"]),
    ("seed bound: schema maximum 2^31-2",
     '_SEED = {"type": "integer", "minimum": 0, "maximum": SEED_MAX}',
     '_SEED = {"type": "integer", "minimum": 0, "maximum": SEED_MAX - 1}',
     [W + "test_answer_key_schema_takes_the_largest_seed"]),
]

FMI = [
    ("units: degC offset 273.0", '"degC": {"K": "1", "offset": "273.15"}',
     '"degC": {"K": "1", "offset": "273.0"}', [F + "test_unit_definitions"]),
    ("units: t/h factor inverted", '"factor": repr(1000.0 / 3600.0)',
     '"factor": repr(3600.0 / 1000.0)', [F + "test_unit_definitions"]),
    ("units: m3/h factor 1/1000", '"factor": repr(1.0 / 3600.0)', '"factor": repr(1.0 / 1000.0)',
     [F + "test_unit_definitions_of_the_bypass"]),
    ("DGen outputs continuous", 'variability="discrete", out=_OUT[n])', "out=_OUT[n])",
     [F + "test_dgen_output_variability"]),
    ("GUID not derived from the variables", 'h.update(flavour.model_description(spec, "{GUID}"))',
     'h.update(b"")', [F + "test_guid_is_derived_from_the_variables"]),
    ("SSP: FGen f[15] not routed to ProcAct", "range(1, 7), *range(8, 16)",
     "range(1, 7), *range(8, 15)", [F + "test_fault_routing_to_every_block_that_uses_it"]),
    ("Example4.ssp: seeds written as Real", '"seed": signed32(seed), "EN": 1,',
     '"seed": float(signed32(seed)), "EN": 1,',
     [F + "test_example4_ssp_bindings_values_and_types"]),
    (".ssv writer: integers written as Real",
     'ET.SubElement(p, q + "Integer", {"value": str(value)})',
     'ET.SubElement(p, q + "Real", {"value": repr(float(value))})',
     [F + "test_ssv_writer_values_and_types"]),
    (".ssv values: direction as float", '"fault_direction": int(s.direction)}',
     '"fault_direction": float(s.direction)}', [F + "test_ssv_writer_values_and_types"]),
    ("FMU: output F is the valve flow Fv", 'nominal=10.0, out=_OUT["F"])',
     'nominal=10.0, out=_OUT["Fv"])', [F + "test_act_fmu_output_f_includes_the_bypass_flow"]),
    ("FMU: state restore drops the variable values", 'self._v.update(state["values"])',
     "self._v.update({})",
     [F + "test_act_fmu_state_restore_brings_back_the_variable_values"]),
]

MUTATIONS = MODEL + PICALC + CORDGEN + WORKBENCH + FMI

# ---- 50 Hz sine reduction: candidate equivalent mutants (run with --equivalent --jit) --------
# "survived" the exhaustive grid test = bit-identical to fdlibm's sin on every ode4/ode5 stage
# argument of the default grid up to 86 400 s, the only arguments sin_cw is used for
# (noise.mains_sine): equivalent on its domain.  "killed" = not equivalent, and the exhaustive
# test sees it (2026-12-22: the two tie cases survived, the downward correction was killed).
SINE_ALL = "tests/test_sine_reduction.py::test_grid_exhaustive"
SINE = [
    ("sine: no tie case at +pi/4 (rh == pi/4_hi)",
     "if rh > _PIO4_HI or (rh == _PIO4_HI and rl > _PIO4_LO):", "if rh > _PIO4_HI:",
     [SINE_ALL]),
    ("sine: no tie case at -pi/4 (rh == -pi/4_hi)",
     "elif rh < -_PIO4_HI or (rh == -_PIO4_HI and rl < -_PIO4_LO):",
     "elif rh < -_PIO4_HI:", [SINE_ALL]),
    ("sine: no correction of n downwards (r < -pi/4)",
     "elif rh < -_PIO4_HI or (rh == -_PIO4_HI and rl < -_PIO4_LO):", "elif False:",
     [SINE_ALL]),
]


def make_copy(dest: Path) -> None:
    """mutation_check's copy plus what the FMU build needs (build_fmu.py, fmu_src/)."""
    import shutil

    _make_copy(dest)
    shutil.copy2(mc.REPO / "build_fmu.py", dest / "build_fmu.py")
    shutil.copytree(mc.REPO / "fmu_src", dest / "fmu_src")


_make_copy = mc.make_copy
mc.make_copy = make_copy


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    equivalent = "--equivalent" in argv
    if equivalent:
        argv.remove("--equivalent")
    mc.MUTATIONS[:] = SINE if equivalent else MUTATIONS
    return mc.main(argv)


if __name__ == "__main__":
    sys.exit(main())
