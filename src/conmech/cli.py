"""Command-line interface: ``conmech list``, ``conmech run NAME``."""

from __future__ import annotations

import argparse
import sys

from . import __version__


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="conmech", description="Constrained mechanical systems (Liu & Li 2002).")
    p.add_argument("--version", action="version", version=f"conmech {__version__}")
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list", help="list the registered examples")
    r = sub.add_parser("run", help="run a registered example and write metrics, CSV and figures")
    r.add_argument("name")
    r.add_argument("--out", default=None, help="output folder (default runs/NAME)")
    r.add_argument("--duration", type=float, default=None, help="simulated time [s]")
    r.add_argument("--no-plot", action="store_true", help="skip the figures")
    return p


def _summary(metrics: dict) -> list[str]:
    keys = ["simulated_time", "wall_time_total", "real_time_factor", "constraint_violation_max",
            "energy_drift_relative", "position_error_final", "position_error_rms_last_half",
            "force_error_final", "force_error_rms_last_half"]
    lines = []
    for k in keys:
        if k in metrics:
            v = metrics[k]
            lines.append(f"  {k:32s} {v:.6g}" if isinstance(v, float) else f"  {k:32s} {v}")
    return lines


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from .examples import get, names, run_example

    try:
        if args.cmd == "list":
            for n in names():
                print(f"{n:22s} {get(n).summary}")
            return 0
        if args.cmd == "run":
            out = args.out or f"runs/{args.name}"
            res = run_example(args.name, out=out, duration=args.duration, plot=not args.no_plot,
                              progress=sys.stderr.isatty())
            print(f"{args.name}: wrote {out}/ ({', '.join(res.metrics.get('files', []))})")
            print("\n".join(_summary(res.metrics)))
            return 0
    except KeyboardInterrupt:
        print("conmech: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # one-line message, no traceback
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        notes = " ".join(getattr(exc, "__notes__", []))
        print(f"conmech: error: {type(exc).__name__}: {msg}" + (f" ({notes})" if notes else ""), file=sys.stderr)
        return 1
    return 2  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
