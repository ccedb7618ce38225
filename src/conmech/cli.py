"""Command-line interface: ``conmech list``, ``conmech show NAME``, ``conmech run NAME|FILE.toml``,
``conmech sweep NAME|FILE.toml``, ``conmech report DIR`` (also ``python -m conmech``)."""

from __future__ import annotations

import argparse
import sys

from . import __version__


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="conmech", description="Constrained mechanical systems (Liu & Li 2002).")
    p.add_argument("--version", action="version", version=f"conmech {__version__}")
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list", help="list the built-in examples (each a scenario file: `conmech show NAME`)")
    sh = sub.add_parser("show", help="print a built-in example's scenario file (to copy and edit)")
    sh.add_argument("name")
    r = sub.add_parser("run", help="run a built-in example or a scenario file and write metrics, CSV and figures")
    r.add_argument("name", help="a built-in example (conmech list) or a scenario file FILE.toml")
    r.add_argument("--out", default=None, help="output folder (default runs/NAME)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="override a scenario key, e.g. --set controller.kp=20 --set control.period=0.002 "
                        "(repeatable; values are TOML: 2.0, [1, 2], true, \"text\")")
    r.add_argument("--duration", type=float, default=None, help="simulated time [s]")
    r.add_argument("--no-plot", action="store_const", const=False, default=None, dest="plot",
                   help="skip the figures")
    r.add_argument("--force", action="store_true", help="write into an output folder that already holds files")
    r.add_argument("--viewer", action="store_const", const=True, default=None,
                   help="also write replay.html: a 3-D replay of the run that opens offline in a browser")
    r.add_argument("--format", choices=("csv", "npz"), default=None, dest="fmt",
                   help="timeseries files: csv (default) or npz (exact, with the run's info)")
    r.add_argument("--every", type=int, default=None, help="write every N-th sample (default 1: all)")
    r.add_argument("--project-initial", action="store_true",
                   help="project an initial state off the constraints instead of refusing it (reported in info)")
    sw = sub.add_parser("sweep", help="run a scenario over a grid of overrides and seeds on Dask; one table of "
                                      "results, summary figures")
    sw.add_argument("name", help="a built-in example or sweep (conmech list), or a scenario file FILE.toml (its "
                                 "[sweep] section gives the defaults)")
    sw.add_argument("--grid", action="append", default=[], metavar="KEY=VALUES",
                    help="an axis: KEY=V1,V2,... or KEY=START:STOP:COUNT or KEY=[V1, V2] (TOML values); "
                         "repeatable, every combination runs")
    sw.add_argument("--seeds", type=int, default=None, help="runs per point, with seed = 0, 1, ... (the sensor noise "
                                                            "and task.offset_spread draw from it)")
    sw.add_argument("--seed-start", type=int, default=None, help="the first seed (default 0)")
    sw.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                    help="override a scenario key in every run (repeatable)")
    sw.add_argument("--duration", type=float, default=None, help="simulated time of every run [s]")
    sw.add_argument("--out", default=None, help="output folder (default runs/sweep-NAME); a re-run into it skips "
                                                "the finished runs")
    sw.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="'local' (default: a Dask LocalCluster, one worker per core), 'serial' (no Dask), or "
                         "a running cluster's scheduler, e.g. tcp://10.0.0.5:8786")
    sw.add_argument("--workers", type=int, default=None, help="local cluster: worker processes (default: cores)")
    sw.add_argument("--metric", action="append", default=None, dest="metrics",
                    help="a headline metric of the summary and figures (repeatable; default the example's targets)")
    sw.add_argument("--save-runs", action="store_true", help="keep each run's metrics, timeseries and figures "
                                                             "in OUT/runs/RUN_ID")
    sw.add_argument("--retry-failed", action="store_true", help="run again the runs that failed in OUT before")
    sw.add_argument("--timeout", type=float, default=None, metavar="S",
                    help="each run's wall-clock budget [s]: a run past it stops and is a failed row")
    sw.add_argument("--no-plot", action="store_const", const=False, default=True, dest="plot",
                    help="skip the figures")
    sw.add_argument("--force", action="store_true", help="write into a folder that holds files but is not a sweep's")
    sw.add_argument("--dry-run", action="store_true", help="list the runs and exit")
    rep = sub.add_parser("report", help="redraw the figures of a saved run from its folder")
    rep.add_argument("dir")
    return p


def _summary(metrics: dict, prefix: str = "") -> list[str]:
    """The headline figures, and those of each run of a multi-run example (``label.key``)."""
    from .examples.base import HEADLINE

    lines = []
    for k in HEADLINE:
        if k in metrics:
            v = metrics[k]
            name = prefix + k
            unit = metrics.get("units", {}).get(k, "")
            unit = f" {unit}" if unit and unit != "-" else ""
            lines.append(f"  {name:40s} {v:.6g}{unit}" if isinstance(v, float) else f"  {name:40s} {v}{unit}")
    if not prefix:
        for label, sub in metrics.items():
            if label not in ("units", "targets") and isinstance(sub, dict) and any(k in sub for k in HEADLINE):
                lines += _summary(sub, f"{label}.")
        targets = metrics.get("targets", {})
        if targets and all(isinstance(t, dict) and "pass" in t for t in targets.values()):
            missed = [f"{k} = {t['value']:.3g} {t['unit']} (target {t['target']})" for k, t in targets.items()
                      if not t["pass"] and isinstance(t["value"], (int, float))]
            lines.append(f"  targets met: {metrics.get('targets_passed')}" + (f"; missed: {'; '.join(missed)}"
                                                                                if missed else ""))
    return lines


def _sweep(args) -> int:
    from pathlib import Path

    from .sweep import plan, sweep

    stem = Path(args.name).stem if args.name.endswith(".toml") else args.name
    out = args.out or f"runs/sweep-{stem}"
    if args.dry_run:
        p = plan(args.name, args.grid, seeds=args.seeds, seed_start=args.seed_start, overrides=args.overrides,
                 duration=args.duration, metrics=args.metrics)
        for r in p.runs:
            print(f"{r.run_id}  {r.case + ': ' if r.case else ''}{'; '.join(r.overrides) or '(the scenario as is)'}")
        print(f"{len(p.runs)} runs", flush=True)
        return 0
    res = sweep(args.name, args.grid, out=out, seeds=args.seeds, seed_start=args.seed_start,
                overrides=args.overrides, duration=args.duration, metrics=args.metrics, scheduler=args.scheduler,
                workers=args.workers, save_runs=args.save_runs, plot=args.plot, retry_failed=args.retry_failed,
                force=args.force, progress=True, timeout=args.timeout)
    print(f"{res.plan.scenario.name}: wrote {out}/ ({', '.join(res.files)})")
    print("\n".join(res.summary()), flush=True)
    if res.failed:  # failed runs: say so, and do not exit 0
        print(f"conmech: {len(res.failed)} of {len(res.rows)} runs failed (status and reason per run in "
              f"{out}/table.csv)", file=sys.stderr)
        return 3
    return 0


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings as ``conmech: warning: Category: message`` (no source line)."""
    print(f"conmech: warning: {category.__name__}: {message}", file=file or sys.stderr)


def main(argv: list[str] | None = None) -> int:
    import warnings

    shown = warnings.showwarning
    warnings.showwarning = _one_line_warning
    try:
        return _main(argv)
    finally:
        warnings.showwarning = shown


def _main(argv: list[str] | None) -> int:
    args = _parser().parse_args(argv)
    from .examples.registry import get, missing_extra, names, run_example

    try:
        if args.cmd == "list":
            from .scenario import builtin, builtin_names, builtin_sweep_names

            shipped = set(builtin_names())
            for n in names():
                need = missing_extra(n)
                about = builtin(n)["description"] if n in shipped else ("" if need else get(n).summary)
                print(f"{n:24s} " + (f"(not installed: {need}) " if need else "") + about, flush=True)
            for n in builtin_sweep_names():
                print(f"{n:24s} (sweep: conmech sweep {n}) {builtin(n)['description']}", flush=True)
            return 0
        if args.cmd == "show":
            from .scenario import builtin_text

            sys.stdout.write(builtin_text(args.name))
            sys.stdout.flush()
            return 0
        if args.cmd == "run":
            from pathlib import Path

            from .scenario import builtin_sweep_names, resolve

            is_file = args.name.endswith(".toml")
            if not is_file and args.name not in builtin_sweep_names():
                get(args.name)  # an unknown name or a missing extra fails before anything else
            sc = resolve(args.name, args.overrides)  # a bad file or override fails before anything runs
            if sc.example is not None:
                get(sc.example)
            out = args.out or f"runs/{Path(args.name).stem if is_file else args.name}"
            res = run_example(sc, out=out, duration=args.duration, plot=args.plot,
                              progress=sys.stderr.isatty(), force=args.force, viewer=args.viewer, fmt=args.fmt,
                              every=args.every, project_initial=args.project_initial)
            print(f"{sc.name}: wrote {out}/ ({', '.join(res.metrics.get('files', []))})")
            print("\n".join(_summary(res.metrics)), flush=True)
            if sc.table("sweep"):
                print(f"conmech: note: {args.name} has a [sweep] section; this ran its scenario once "
                      f"(`conmech sweep {args.name}` runs the sweep)", file=sys.stderr)
            return 0
        if args.cmd == "sweep":
            return _sweep(args)
        if args.cmd == "report":
            from .examples.registry import report

            files = report(args.dir)
            print(f"{args.dir}: redrew {', '.join(p.name for p in files)}")
            return 0
    except BrokenPipeError:  # e.g. `conmech list | head`: the reader left; stay quiet
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print("conmech: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # one-line message, no traceback
        text = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)  # no repr quotes
        msg = text.strip().splitlines()[0] if text.strip() else type(exc).__name__
        notes = " ".join(getattr(exc, "__notes__", []))
        print(f"conmech: error: {type(exc).__name__}: {msg}" + (f" ({notes})" if notes else ""), file=sys.stderr)
        return 1
    return 2  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
