"""Command line: ``dablib-fmi dgen | plot | build | ssp | benchmark | hidden | score``.

Interface: interface.md §1.

``dgen`` runs one DGen scenario (:func:`dablib_fmi.sim.blocks.dgen`, or DGen.fmu), ``plot``
draws a run, ``build`` builds the FMUs; ``benchmark``, ``hidden`` and ``score`` are the
workbench's (:mod:`dablib_fmi.workbench.commands`, docs/workbench.md).  Errors in the arguments
exit with code 2 and a message naming the parameter; nothing is written then.  The values are
checked by :mod:`dablib_fmi.parsers` (the same parsers as the Python API and the FMUs), the
output file or directory before anything is simulated; an operating-system error while writing
(read-only or full file system) also exits with code 2 and one line naming the path and the
reason (docs/validation.md).  The sub-commands import what they need when they run, so that
``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .lifecycle import INTERRUPTED, exit_interrupted, install_sigint, interrupted

__all__ = ["main"]


def _dgen(args: argparse.Namespace) -> int:
    from .feedback import compile_notice, run_bar
    from .io import check_output_file, write_table
    from .parsers import parse_t_stop
    from .sim.blocks import dgen
    from .sim.scenarios import scenario

    sc = scenario(args.fault, args.mode)  # refuses invalid pairs before any work
    t_stop = sc.horizon if args.t_stop is None else parse_t_stop(args.t_stop)
    out = check_output_file(args.out, "--out")  # writable, before the simulation
    fmu = None
    if args.engine == "fmu":
        try:
            import fmpy  # noqa: F401

            from .fmi.host import check_fmu, default_fmu
        except ImportError as exc:
            raise ValueError(f"--engine fmu needs FMPy and pythonfmu ({exc}); install them "
                             "with pip install -e '.[fmu]', or use --engine core") from None
        # only an FMU the user named, or the one dablib-fmi builds in its user cache
        # (fmi.host.fmu_cache_dir): never a file that happens to lie in the working directory
        if args.fmu is None:
            try:
                fmu = default_fmu("DGen")
            except Exception as exc:  # noqa: BLE001 - any build failure means: not available
                why = " ".join(str(exc).split())[:300]  # one line
                raise ValueError(f"DGen.fmu could not be built here ({why}); build it with "
                                 "`dablib-fmi build` and pass --fmu PATH, or use --engine "
                                 "core") from None
        else:
            fmu = args.fmu
        check_fmu(fmu, "DGen", "--fmu")  # one line naming the file if it is not DGen.fmu
    elif args.fmu is not None:
        raise ValueError("--fmu goes with --engine fmu")
    compile_notice()  # on a terminal, when the kernel is not cached yet
    bar = run_bar(t_stop, sc.name)  # on a terminal: simulated seconds
    try:
        if args.engine == "fmu":
            from .fmi.host import run_dgen_fmu

            data = run_dgen_fmu(sc.fault, sc.mode, t_stop, solver=args.solver,
                                step_size=args.step_size, noise_seed=args.noise_seed,
                                fmu_path=fmu, progress=bar)
            units = None
        else:
            res = dgen(sc.fault, sc.mode, t_stop, solver=args.solver,
                       step_size=args.step_size, noise_seed=args.noise_seed, progress=bar)
            data, units = res.data, res.units
    finally:
        if bar is not None:
            bar.close()
    write_table(out, data, units)
    print(f"{sc.name}: {len(data)} rows, t = 0..{t_stop:g} s -> {out}")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from .workbench.plots import plot_run

    png = plot_run(args.run, args.out)
    print(f"wrote {png}")
    return 0


def _build(args: argparse.Namespace) -> int:
    if args.fmi == "3":
        from .fmi.build3 import build_all3

        paths = build_all3(args.out or "dist/fmi3")
    else:
        from .fmi.build import build_all

        paths = build_all(args.out or "dist")
    for path in paths:
        print(f"built {path}")
    return 0


def _ssp(args: argparse.Namespace) -> int:
    from .fmi.ssp_faults import fgen_parameters, write_fault_ssp

    out = Path(args.out)
    if out.suffix.lower() != ".ssp":
        raise ValueError(f"--out must end in .ssp, got {args.out!r}")
    if not out.parent.exists():
        raise ValueError(f"--out: directory {str(out.parent)!r} does not exist")
    if args.start is not None:  # named here (fgen_parameters says "fault start")
        from .parsers import parse_time

        parse_time(args.start, "--start")
    fgen_parameters(args.fault, args.mode, args.start)  # refuses a bad scenario first
    fmus = Path(args.fmus)
    if not fmus.is_dir():
        raise ValueError(f"--fmus: directory {args.fmus!r} does not exist (run "
                         "`dablib-fmi build` first)")
    path = write_fault_ssp(out, fmus, args.fault, args.mode, args.start)
    print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests)."""
    from .parsers import number, seed

    p = argparse.ArgumentParser(prog="dablib-fmi", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("dgen", help="run the DGen benchmark data generator for one scenario")
    d.add_argument("--fault", required=True, help="1..19, f1..f19 or none")
    d.add_argument("--mode", required=True,
                   help="abrupt-small, abrupt-medium, abrupt-large or incipient")
    d.add_argument("--t-stop", type=number("--t-stop"), default=None,
                   help="stop time [s], whole seconds up to 1e6 (default: the scenario's "
                        "Step I horizon)")
    d.add_argument("--solver", choices=("ode4", "ode5"), default="ode4")
    d.add_argument("--engine", choices=("core", "fmu"), default="core")
    d.add_argument("--noise-seed", type=seed("--noise-seed"), default=0,
                   help="0 = DABLib's channel seeds; 1..2147483647 (2^31-1) derive all "
                        "channel seeds")
    d.add_argument("--step-size", type=number("--step-size"), default=0.0025,
                   help="solver step [s], 1e-5..1, must divide 1 s (default 0.0025)")
    d.add_argument("--fmu", default=None,
                   help="DGen.fmu for --engine fmu (default: one built from the installed "
                        "sources into ~/.cache/dablib-fmi/fmu; never one of the working "
                        "directory unless named here)")
    d.add_argument("--out", required=True, help="output file (.csv or .parquet)")
    d.set_defaults(func=_dgen)

    pl = sub.add_parser("plot", help="plot a dgen run (CSV) in the manner of the manual's Fig. 31")
    pl.add_argument("run", help="CSV file written by 'dablib-fmi dgen'")
    pl.add_argument("--out", default=None, help="PNG file (default: RUN with .png)")
    pl.set_defaults(func=_plot)

    b = sub.add_parser("build", help="build the FMUs (ACT, ExtAct, ProcAct, DGen)")
    b.add_argument("--out", default=None,
                   help="output directory (default dist/, with --fmi 3 dist/fmi3/)")
    b.add_argument("--fmi", choices=("2", "3"), default="2",
                   help="FMI version: 2 (default: all FMUs, Example4.ssp, fault sets) or 3 "
                        "(ACT, ExtAct, ProcAct, DGen as FMI 3.0)")
    b.set_defaults(func=_build)

    s = sub.add_parser("ssp", help="write Example4.ssp with a scheduled fault (FGen binding)")
    s.add_argument("--fault", required=True, help="1..19, f1..f19 or none")
    s.add_argument("--mode", required=True,
                   help="abrupt-small, abrupt-medium, abrupt-large or incipient")
    s.add_argument("--start", type=number("--start"), default=None,
                   help="fault start From [s] (default DGen's 900 s)")
    s.add_argument("--fmus", default="dist", help="folder with the built FMUs (default dist/)")
    s.add_argument("--out", required=True, help="the .ssp file to write")
    s.set_defaults(func=_ssp)

    from .workbench.commands import add_subcommands

    add_subcommands(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``dablib-fmi`` console script; returns the exit code."""
    command = "?"
    try:  # Ctrl-C at any moment, also while the modules are still being imported: exit 130
        try:
            from . import lifecycle

            if argv is None:  # the process's command line: a Ctrl-C is remembered
                install_sigint()
            parser = build_parser()
            args = parser.parse_args(argv)
            command = args.command
            lifecycle.install_sigterm()
            return args.func(args)
        except BaseException as exc:  # a Ctrl-C that a library turned into another error
            if interrupted() and not isinstance(exc, KeyboardInterrupt):
                raise KeyboardInterrupt from exc
            raise
    except ValueError as exc:  # one line, whatever the message (a library's may hold several)
        print(f"dablib-fmi {command}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except OSError as exc:  # read-only or full file system, ...: one line, path and reason
        where = f"{str(exc.filename)!r}: " if exc.filename is not None else ""
        print(f"dablib-fmi {command}: error: {where}{exc.strerror or exc}",
              file=sys.stderr)
        return 2
    except RuntimeError as exc:  # e.g. an FMU that failed (its log is in the message)
        print(f"dablib-fmi {command}: failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(INTERRUPTED, file=sys.stderr)
        if argv is None:  # the process's command line: make sure the exit code is 130
            exit_interrupted()
        return 130
    except BaseException as exc:
        lifecycle = sys.modules.get(f"{__package__}.lifecycle")
        if lifecycle is None or not isinstance(exc, lifecycle.Terminated):
            raise
        print(f"dablib-fmi {command}: terminated (SIGTERM); no partial output was kept",
              file=sys.stderr)
        return lifecycle.EXIT_TERMINATED


if __name__ == "__main__":
    sys.exit(main())
