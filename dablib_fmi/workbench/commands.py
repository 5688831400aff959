"""Benchmark workbench sub-commands (benchmark, hidden, score) — registered by the CLI.

The logic lives in :mod:`dablib_fmi.workbench.manifest` (generation, manifest, resume, workers),
:mod:`dablib_fmi.workbench.hidden` (scenario files, CorDGen, answer keys) and
:mod:`dablib_fmi.workbench.scoring` (PICalc scores, summary tables); see ``docs/workbench.md``.
Errors are ``ValueError`` (the CLI prints them and exits with code 2).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..parsers import integer, number, seed

__all__ = ["add_subcommands"]


def _formats(args: argparse.Namespace) -> tuple[str, ...]:
    fmt = "both" if args.csv and args.format == "parquet" else args.format
    return {"parquet": ("parquet",), "csv": ("csv",), "both": ("parquet", "csv")}[fmt]


def _check_step_size(step_size: float) -> None:
    from ..sim.engine import check_step

    check_step(step_size, 1.0, "DGen's 1 s sample time")


def _options(args: argparse.Namespace) -> dict:
    """The sub-command and its options, as recorded in the manifest."""
    return {k: v for k, v in vars(args).items() if k not in ("func", "batch")}


def _print_report(rep, what: str) -> None:
    n_gen, n_skip = len(rep.generated), len(rep.skipped)
    rate = rep.simulated_s / rep.wall_s if rep.wall_s > 0 and n_gen else 0.0
    msg = (f"{what}: {n_gen} run(s) generated, {n_skip} skipped (complete, verified by "
           f"SHA-256); {rep.simulated_s:.0f} s simulated in {rep.wall_s:.1f} s wall")
    if n_gen:
        msg += f" ({rate:.0f} simulated s per wall s)"
    print(msg + f" -> {rep.manifest}")


def _benchmark(args: argparse.Namespace) -> int:
    from . import manifest, plans

    if args.step != 1:
        hint = ("Step II data sets come from a scenario file: dablib-fmi hidden --scenarios "
                "FILE --out DIR" if args.step == 2 else
                "Step III uses real plant data (Lublin Sugar Factory); it is not generated")
        raise ValueError(f"--step {args.step}: only Step I is generated here. {hint}")
    _check_step_size(args.step_size)
    formats = _formats(args)
    if args.scenarios:
        if args.faults or args.modes:
            raise ValueError("--scenarios replaces the Step I selection; drop --faults/--modes")
        if args.engine == "fmu":
            raise ValueError("custom scenarios run CorDGen, which has no FMU (DGen.fmu has "
                             "only the 44 Step I scenarios); use --engine core")
        from .hidden import custom_plan, load_scenarios

        scs = load_scenarios(args.scenarios, step_size=args.step_size)
        seeds = plans.seeds_for(args.runs, args.first_seed)
        t_stop = None
        if args.t_stop is not None:
            t_stop = plans.check_t_stop(args.t_stop, "--t-stop", args.step_size)
        plan = custom_plan(scs, seeds, t_stop=t_stop)
        engine, step = "core", "custom"
    else:
        plan = plans.step1_plan(
            args.faults, args.modes, runs=args.runs, first_seed=args.first_seed,
            t_stop=args.t_stop, reference=not args.no_reference,
            reference_t_stop=args.reference_t_stop, step_size=args.step_size)
        engine, step = args.engine or "core", "1"
    if args.fmu and engine != "fmu":
        raise ValueError("--fmu goes with --engine fmu")
    cfg = plans.GenConfig(kind="benchmark", step=step, engine=engine, solver=args.solver,
                             step_size=args.step_size, formats=formats,
                             fmu_path=args.fmu)
    rep = manifest.generate(plan, args.out, cfg, jobs=args.jobs, scheduler=args.scheduler,
                            progress=False if args.no_progress else None,
                            command=_options(args), batch=args.batch)
    _print_report(rep, "benchmark")
    return 0


def _hidden(args: argparse.Namespace) -> int:
    from .hidden import generate_hidden

    _check_step_size(args.step_size)
    rep = generate_hidden(args.scenarios, args.out, key=args.key, formats=_formats(args),
                          solver=args.solver, step_size=args.step_size, jobs=args.jobs,
                          scheduler=args.scheduler,
                          progress=False if args.no_progress else None,
                          command=_options(args), batch=args.batch)
    _print_report(rep, "hidden")
    print(f"answer key (keep it apart from the data): {rep.results['answer_key']}")
    return 0


def _score(args: argparse.Namespace) -> int:
    from . import scoring

    data, dec = Path(args.data), Path(args.decisions)
    if data.is_dir():
        if any(v is not None for v in (args.fault, args.mode, args.t_on, args.t_hor)):
            raise ValueError("--fault/--mode/--t-on/--t-hor apply to a single run; a data-set "
                             "directory takes the zones from its manifest or the --key")
        scores, summary, paths = scoring.score_directory(data, dec, args.out, key=args.key,
                                                         plot=args.plot)
        print(scoring.summary_markdown(summary))
        for sc in scores:
            for note in sc.notes:
                print(f"note: {sc.run_id}: {note}", file=sys.stderr)
        unscored = paths.pop("_unscored", [])
        if unscored:
            print(f"not scored (no decision file): {', '.join(unscored)}", file=sys.stderr)
        for name, p in paths.items():
            if not name.startswith("plot:"):
                print(f"wrote {p}")
        return 0
    if dec.is_dir():
        raise ValueError("--decisions is a directory but --data is a single run; give the run's "
                         "decision file")
    s = scoring.score_run(data, dec, key=args.key, fault=args.fault, mode=args.mode,
                          t_on=args.t_on, t_hor=args.t_hor)
    prefix = Path(args.out) if args.out else dec.with_name(dec.stem + ".score")
    pj, pc = scoring.write_score(s, prefix)
    print(scoring.format_score(s))
    for note in s.notes:
        print(f"note: {note}", file=sys.stderr)
    print(f"wrote {pj}\nwrote {pc}")
    if args.plot:
        from .plots import plot_score

        print(f"wrote {plot_score(s, prefix.with_name(prefix.name + '.png'))}")
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--jobs", type=integer("--jobs", 1), default=None,
                   help="local worker processes (default: all cores; ignored with --scheduler)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run on the workers of this Dask distributed scheduler")
    p.add_argument("--solver", choices=("ode4", "ode5"), default="ode4")
    p.add_argument("--step-size", type=number("--step-size"), default=0.0025,
                   help="solver step [s], must divide 1 s (default 0.0025)")
    p.add_argument("--format", choices=("parquet", "csv", "both"), default="parquet",
                   help="file format of the runs (default parquet)")
    p.add_argument("--csv", action="store_true", help="also write CSV (same as --format both)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress display (it is shown only on a terminal anyway)")
    p.add_argument("--batch", action=argparse.BooleanOptionalAction, default=None,
                   help="run the core engine's runs in lockstep batches of up to 8 lanes (the "
                        "default; the same files); --no-batch (or DABLIB_FMI_BATCH=0) runs "
                        "each alone; see docs/workbench.md")


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Register the workbench sub-commands on the ``dablib-fmi`` parser."""
    b = sub.add_parser("benchmark", help="generate the Step I data set (or custom scenarios)",
                       description="Generate the 44 Step I scenarios plus the NO FAULT "
                                   "reference run into DIR, resumable; see docs/workbench.md.")
    b.add_argument("--step", type=int, default=1, help="benchmark step (only 1 is generated)")
    b.add_argument("--out", required=True, help="output directory (new, empty, or a set to "
                                                "resume)")
    b.add_argument("--faults", default=None, help="comma list, e.g. 1,f13,19 (default: all)")
    b.add_argument("--modes", default=None,
                   help="comma list of abrupt-small, abrupt-medium, abrupt-large, incipient")
    b.add_argument("--scenarios", default=None, metavar="FILE",
                   help="custom scenarios (TOML/JSON, CorDGen) instead of the Step I set")
    b.add_argument("--runs", type=integer("--runs", 1), default=1,
                   help="noise realisations per scenario (seeds first-seed, first-seed+1, ...)")
    b.add_argument("--first-seed", type=seed("--first-seed"), default=0,
                   help="noise_seed of the first realisation, 0..2147483647 (2^31-1; default "
                        "0 = DABLib's seeds)")
    b.add_argument("--engine", choices=("core", "fmu"), default=None,
                   help="core: the Python core, in lockstep batches (default); fmu: DGen.fmu "
                        "through FMPy, one run at a time (bit-identical files)")
    b.add_argument("--fmu", default=None, metavar="PATH",
                   help="DGen.fmu to use (default: built from the installed sources on first "
                        "use)")
    b.add_argument("--t-stop", type=number("--t-stop"), default=None,
                   help="run every scenario to this time [s] instead of its horizon")
    b.add_argument("--reference-t-stop", type=number("--reference-t-stop"), default=None,
                   help="length of the NO FAULT reference run [s] (default 1500 or --t-stop)")
    b.add_argument("--no-reference", action="store_true", help="no NO FAULT reference run")
    _common(b)
    b.set_defaults(func=_benchmark)

    h = sub.add_parser("hidden", help="generate a Step II hidden-fault data set + answer key",
                       description="CorDGen data sets from a scenario file, without labels; "
                                   "the answer key goes to a separate file.")
    h.add_argument("--scenarios", required=True, metavar="FILE", help="scenario file (TOML/JSON)")
    h.add_argument("--out", required=True, help="output directory for the data")
    h.add_argument("--key", default=None, metavar="FILE.json",
                   help="answer key (default: <out>-answer-key.json beside the directory)")
    _common(h)
    h.set_defaults(func=_hidden)

    s = sub.add_parser("score", help="score FDI decisions with PICalc (12 indexes)",
                       description="Score a decision file against a run, or a directory of "
                                   "decision files against a data set (summary tables).")
    s.add_argument("--data", required=True, help="run file (.parquet/.csv) or data-set directory")
    s.add_argument("--decisions", required=True,
                   help="decision file (t, DD, PID, CID, FFID, f1..f19) or a directory of "
                        "<run_id>.csv files")
    s.add_argument("--out", default=None,
                   help="output prefix (single run; default DECISIONS.score) or directory "
                        "(default DECISIONS/scores)")
    s.add_argument("--key", default=None, help="answer key of a hidden data set")
    s.add_argument("--fault", default=None, help="Step I zone for a run without labels")
    s.add_argument("--mode", default=None, help="Step I zone for a run without labels")
    s.add_argument("--t-on", type=number("--t-on"), default=None, help="zone 'Other': start [s]")
    s.add_argument("--t-hor", type=number("--t-hor"), default=None, help="zone 'Other': end [s]")
    s.add_argument("--plot", action="store_true", help="also write a PNG with the decisions")
    s.set_defaults(func=_score)
