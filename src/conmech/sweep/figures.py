"""A sweep's summary: the table over seeds (``summary.md``) and the figures — each headline metric
against each parameter with the seeds' spread, heatmaps for pairs of parameters, and the map of
the failures."""

from __future__ import annotations

import re
from itertools import combinations
from pathlib import Path

import numpy as np

from ..scenario import SCHEMA

__all__ = ["summary_table", "write_figures", "parameter_label", "failure_groups"]

_UNITS = {k.path: k.unit for k in SCHEMA}


def parameter_label(key: str) -> str:
    """A parameter's axis label with its unit from the scenario schema (``control.period [s]``)."""
    unit = _UNITS.get(re.sub(r"\[\d+\]", "[]", key), "")
    return f"{key} [{unit}]" if unit else key


def _metric_label(result, m: str) -> str:
    unit = result.units.get(m, "")
    return f"{m} [{unit}]" if unit and unit != "-" else m


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(v) -> float | None:
    """A finite number, else None (the summary counts the non-finite ones apart)."""
    return float(v) if _is_number(v) and np.isfinite(v) else None


def _varying(result) -> list[str]:
    out = []
    for p in result.plan.parameters:
        if len({str(r.get(p)) for r in result.rows}) > 1:
            out.append(p)
    return out


def _levels(result, p: str) -> list:
    """The values a parameter takes, in plan order."""
    seen = {}
    for r in result.rows:
        seen.setdefault(str(r.get(p)), r.get(p))
    return list(seen.values())


def _numeric(levels) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in levels)


def failure_groups(rows) -> list[list[str]]:
    """The failure reasons of ``rows``, grouped by their text with the numbers left out (largest
    group first)."""
    groups: dict[str, list[str]] = {}
    for r in rows:
        text = r.get("error", "")
        groups.setdefault(re.sub(r"\d[\d.e+-]*", "#", text), []).append(text)
    return sorted(groups.values(), key=len, reverse=True)


def _fmt(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def summary_table(result) -> str:
    """Markdown: one row per point (case and grid values), with each headline metric's mean,
    standard deviation and range over the point's seeds, the runs completed, and why the others
    failed.

    Parameters
    ----------
    result : SweepResult

    Returns
    -------
    str
        The Markdown table and a line counting the failures (``summary.md``).
    """
    params = result.plan.parameters
    heads = result.headline()
    groups: dict[tuple, list[dict]] = {}
    for r in result.rows:
        groups.setdefault(tuple(str(r.get(p)) for p in params), []).append(r)
    cols = [parameter_label(p) if p != "case" else "case" for p in params] + ["runs ok"] + \
        [_metric_label(result, m) for m in heads] + ["failures"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    seeds = len(result.plan.seeds) > 1
    for rows in groups.values():
        ok = [r for r in rows if r.get("status") == "ok"]
        cells = [_fmt(rows[0].get(p)) for p in params] + [f"{len(ok)} / {len(rows)}"]
        for m in heads:
            v = np.array([x for x in (_number(r.get(m)) for r in ok) if x is not None])
            odd = sum(1 for r in ok if _is_number(r.get(m)) and not np.isfinite(r.get(m)))
            note = f" ({odd} not finite)" if odd else ""
            if v.size == 0:
                cells.append("n/a" + note if odd else "")
            elif seeds and v.size > 1:
                cells.append(f"{v.mean():.3g} ± {v.std(ddof=1):.2g} ({v.min():.3g} – {v.max():.3g}){note}")
            else:
                cells.append(f"{v.mean():.3g}{note}")
        groups_of = failure_groups([r for r in rows if r.get("status") != "ok"])
        cells.append("; ".join(f"{len(g)}x {g[0][:90]}" for g in groups_of).replace("|", "/"))
        lines.append("| " + " | ".join(cells) + " |")
    n, bad = len(result.rows), len(result.failed)
    lines += ["", (f"{bad} of {n} runs failed." if bad else f"All {n} runs completed.")
              + (f" Each point: {len(result.plan.seeds)} seeds (mean ± standard deviation (min – max))." if seeds
                 else "")]
    return "\n".join(lines)


def write_figures(result, out: str | Path) -> list[Path]:
    """Write ``sweep_metrics.png``, ``sweep_heatmaps.png`` (two parameters or more) and
    ``sweep_failures.png`` into ``out``; returns the files.

    Parameters
    ----------
    result : SweepResult
    out : path
    """
    import matplotlib

    matplotlib.use("Agg")
    from ..examples.plotting import figure, save

    out = Path(out)
    heads = result.headline()
    varying = _varying(result)
    files = []
    ok = [r for r in result.rows if r.get("status") == "ok"]
    xs = varying or ["seed"]
    if heads and ok:
        fig, ax = figure(len(heads), len(xs), figsize=(4.6 * len(xs) + 1, 3.2 * len(heads) + 0.8))
        for i, m in enumerate(heads):
            for j, p in enumerate(xs):
                _metric_panel(ax[i, j], result, ok, m, p, [q for q in varying if q != p])
        fig.suptitle(f"{result.plan.scenario.name}: each headline metric against each parameter\n"
                     f"(dots: runs; markers and bars: mean and range over the seeds)")
        files.append(save(fig, out / "sweep_metrics.png"))
    pairs = list(combinations(varying, 2))[:3]
    if heads and ok and pairs:
        fig, ax = figure(len(pairs), len(heads), figsize=(4.8 * len(heads) + 1, _height(result, pairs) * len(pairs)))
        for i, (a, b) in enumerate(pairs):
            for j, m in enumerate(heads):
                _heatmap(fig, ax[i, j], result, a, b, lambda rows, m=m: _mean(rows, m), _metric_label(result, m))
        fig.suptitle(f"{result.plan.scenario.name}: mean over the seeds (and the other parameters)")
        files.append(save(fig, out / "sweep_heatmaps.png"))
    files.append(_failure_map(result, varying, out, figure, save))
    return files


def _mean(rows, m):
    ok = [r for r in rows if r.get("status") == "ok"]
    v = [x for x in (_number(r.get(m)) for r in ok) if x is not None]
    if v:
        return float(np.mean(v)), f"{np.mean(v):.3g}"
    return np.nan, ("n/a" if ok else "failed")


def _positions(levels):
    if _numeric(levels):
        return {str(v): float(v) for v in levels}, None
    return {str(v): float(i) for i, v in enumerate(levels)}, [str(v) for v in levels]


def _metric_panel(a, result, ok, m, p, others):
    levels = _levels(result, p)
    pos, labels = _positions(levels)
    combos: dict[tuple, list[dict]] = {}
    for r in ok:
        combos.setdefault(tuple(str(r.get(q)) for q in others), []).append(r)
    pooled = len(combos) > 6
    groups = {(): ok} if pooled else combos
    # side by side at one x: a small fraction of the axis (numbers), or of one category's slot
    width = (max(pos.values()) - min(pos.values()) or 1.0) * 0.012 if labels is None else 0.5 / max(len(groups), 1)
    for k, (combo, rows) in enumerate(groups.items()):
        by_x: dict[str, list[float]] = {}
        for r in rows:
            v = _number(r.get(m))
            if v is not None:
                by_x.setdefault(str(r.get(p)), []).append(v)
        if not by_x:
            continue
        keys = [s for s in pos if s in by_x]
        x = np.array([pos[s] for s in keys]) + (k - (len(groups) - 1) / 2) * width
        mean = np.array([np.mean(by_x[s]) for s in keys])
        lo = mean - np.array([np.min(by_x[s]) for s in keys])
        hi = np.array([np.max(by_x[s]) for s in keys]) - mean
        label = ", ".join(f"{q}={c}" for q, c in zip(others, combo)) if combo else None
        line = a.errorbar(x, mean, yerr=[lo, hi], fmt="o-" if labels is None else "o", ms=4, capsize=3, lw=1,
                          label=label)
        for xi, s in zip(x, keys):
            a.plot(np.full(len(by_x[s]), xi), by_x[s], ".", color=line[0].get_color(), alpha=0.35, ms=3)
    vals = [v for v in (_number(r.get(m)) for r in ok) if v is not None]
    if vals and min(vals) > 0 and max(vals) / min(vals) > 100:
        a.set_yscale("log")
    if labels is not None:
        a.set_xticks(range(len(labels)), labels, rotation=35 if len(labels) > 4 else 0,
                     ha="right" if len(labels) > 4 else "center", fontsize=7)
    a.set_xlabel(parameter_label(p) if p not in ("case", "seed") else p)
    a.set_ylabel(_metric_label(result, m), fontsize=8)
    if pooled:
        a.set_title(f"pooled over {', '.join(others)}", fontsize=8)
    elif others and len(groups) > 1:
        a.legend(fontsize=6)


def _heatmap(fig, a, result, pa, pb, value, label):
    """Cells over the levels of two parameters: ``value(rows) -> (number, text)`` of each cell's runs
    (the parameter with more levels on the vertical axis, where long labels read)."""
    pa, pb = _tall_last(result, pa, pb)
    la, lb = _levels(result, pa), _levels(result, pb)
    grid = np.full((len(lb), len(la)), np.nan)
    for i, vb in enumerate(lb):
        for j, va in enumerate(la):
            rows = [r for r in result.rows if str(r.get(pa)) == str(va) and str(r.get(pb)) == str(vb)]
            if rows:
                grid[i, j], text = value(rows)
                a.text(j, i, text, ha="center", va="center", fontsize=7, color="w",
                       bbox={"facecolor": "k", "alpha": 0.25, "lw": 0, "pad": 1})
    finite = grid[np.isfinite(grid)]
    norm = None  # a logarithmic colour scale for values over more than two decades
    if finite.size and finite.min() > 0 and finite.max() / finite.min() > 100:
        from matplotlib.colors import LogNorm

        norm = LogNorm(finite.min(), finite.max())
    im = a.imshow(grid, origin="lower", aspect="auto", cmap="viridis", norm=norm)
    a.set_xticks(range(len(la)), [_fmt(v) for v in la], rotation=35 if len(la) > 4 else 0,
                 ha="right" if len(la) > 4 else "center", rotation_mode="anchor", fontsize=7)
    a.set_yticks(range(len(lb)), [_fmt(v) for v in lb], fontsize=7)
    a.set_xlabel(parameter_label(pa) if pa != "case" else pa)
    a.set_ylabel(parameter_label(pb) if pb != "case" else pb)
    a.set_title(label, fontsize=8)
    fig.colorbar(im, ax=a, label=label)


def _tall_last(result, pa, pb):
    return (pb, pa) if len(_levels(result, pa)) > len(_levels(result, pb)) else (pa, pb)


def _height(result, pairs, per_row=3.8) -> float:
    """A figure row's height: enough for the longest vertical axis of its heatmaps."""
    return max(per_row, max((0.3 * max(len(_levels(result, a)), len(_levels(result, b))) + 1.5
                             for a, b in pairs), default=per_row))


def _failed_cell(rows):
    bad = sum(r.get("status") != "ok" for r in rows)
    return bad / len(rows), f"{bad}/{len(rows)}"


def _failure_map(result, varying, out, figure, save) -> Path:
    """Failed runs over the parameters: a heatmap of the failed fraction per pair of parameters, or
    bars per level of the one parameter (per seed when nothing else varies)."""
    n, bad = len(result.rows), len(result.failed)
    pairs = list(combinations(varying, 2))[:3]
    if pairs:
        fig, ax = figure(1, len(pairs), figsize=(5.2 * len(pairs) + 1, _height(result, pairs, 4.2)))
        for j, (pa, pb) in enumerate(pairs):
            _heatmap(fig, ax[0, j], result, pa, pb, _failed_cell, "failed runs / runs")
    else:
        p = varying[0] if varying else "seed"
        levels = _levels(result, p)
        counts = [[r for r in result.rows if str(r.get(p)) == str(v)] for v in levels]
        fig, ax = figure(1, 1, figsize=(max(5.0, 0.5 * len(levels) + 2), 4.2))
        a = ax[0, 0]
        x = np.arange(len(levels))
        a.bar(x, [len(c) for c in counts], color="0.85", label="runs")
        a.bar(x, [sum(r.get("status") != "ok" for r in c) for c in counts], color="tab:red", label="failed")
        a.set_xticks(x, [_fmt(v) for v in levels], rotation=35 if len(levels) > 4 else 0,
                     ha="right" if len(levels) > 4 else "center", fontsize=7)
        a.set_xlabel(parameter_label(p) if p not in ("case", "seed") else p)
        a.set_ylabel("runs [-]")
        a.legend(fontsize=7)
    fig.suptitle(f"{result.plan.scenario.name}: {bad} of {n} runs failed")
    return save(fig, out / "sweep_failures.png")
