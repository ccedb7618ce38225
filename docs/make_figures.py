"""Run every example with its shipped scenario and write its documentation page with its figures.

    python docs/make_figures.py [NAME ...]   # all examples by default

For each example: runs ``conmech run NAME`` (the shipped scenario file, its full duration) into a
temporary folder, copies the figures to ``docs/examples/figures/NAME/`` and writes
``docs/examples/NAME.md`` — what the example shows, its figures, the targets with the measured
values, and the scenario file itself (included from the package, so it is always the current one).
"""

from __future__ import annotations

import inspect
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

from conmech.examples.registry import get, missing_extra, names, run_example

DOCS = Path(__file__).parent / "examples"


def _fmt(v) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def page(name: str, metrics: dict, figures: list[str], wall: float) -> str:
    ex = get(name)
    # the module's docstring when the module runs this example alone, else the run function's
    module = sys.modules[ex.run.__module__]
    alone = sum(get(n).run.__module__ == ex.run.__module__ for n in names() if not missing_extra(n)) == 1
    doc = (inspect.getdoc(module) if alone else None) or inspect.getdoc(ex.run) or inspect.getdoc(module) or ""
    lines = [f"# `{name}`", "", ex.summary + ".", ""]
    if ex.reference:
        lines += [f"*Reference:* {ex.reference}.", ""]
    lines += ["```bash", f"conmech run {name} --out runs/{name}      # this page's run",
              f"conmech show {name} > my_{name.replace('-', '_')}.toml   # its scenario file, to edit", "```", ""]
    lines += ["## Figures", ""]
    for f in figures:
        lines += [f"![{f}](figures/{name}/{f})", ""]
    targets = metrics.get("targets", {})
    if targets:
        lines += ["## Targets", "",
                  f"Measured with the shipped scenario ({metrics.get('simulated_time', metrics.get('duration', ''))} s "
                  f"simulated, {wall:.0f} s wall on {platform.machine()} with {platform.python_implementation()} "
                  f"{platform.python_version()}): {metrics.get('targets_passed', '')} met.", "",
                  "| metric | value | unit | target | met |", "|---|---|---|---|---|"]
        for k, t in targets.items():
            lines.append(f"| `{k}` | {_fmt(t['value'])} | {t['unit']} | {t['target']} | "
                         f"{'yes' if t['pass'] else '**no**'} |")
        lines.append("")
    if metrics.get("runs_total"):
        lines += [f"{metrics['runs_total'] - metrics.get('runs_failed', 0)} of {metrics['runs_total']} runs "
                  f"completed.", ""]
    lines += ["## About this example", "", doc, "", "## The scenario file", "",
              f"```{{literalinclude}} ../../src/conmech/scenario/files/{name}.toml", ":language: toml", "```", ""]
    return "\n".join(lines)


def main(selected: list[str]) -> None:
    DOCS.mkdir(exist_ok=True)
    for name in selected or names():
        if missing_extra(name):
            print(f"{name}: skipped ({missing_extra(name)})")
            continue
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            out = run_example(name, out=tmp, progress=True)
            wall = time.perf_counter() - t0
            dest = DOCS / "figures" / name
            if dest.exists():
                shutil.rmtree(dest)
            dest.mkdir(parents=True)
            figures = sorted(p.name for p in Path(tmp).glob("*.png"))
            for f in figures:
                shutil.copy(Path(tmp) / f, dest / f)
        (DOCS / f"{name}.md").write_text(page(name, out.metrics, figures, wall))
        print(f"{name}: {len(figures)} figures, {wall:.0f} s, targets {out.metrics.get('targets_passed', '-')}",
              flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
