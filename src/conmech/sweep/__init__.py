"""Parameter and robustness sweeps on Dask (``conmech sweep``).

:func:`sweep` runs the product of a scenario's cases, grid values and seeds — each a full run of
the scenario — on a ``dask.distributed`` cluster (a local one, one worker process per core, by
default; an existing one by its scheduler address; or a plain loop), streams a row per run into
one table (CSV and Parquet), skips the runs a folder already holds, and draws the summary
figures. Needs the ``sweep`` extra (``pip install 'conmech[sweep]'``).
"""

from .core import (
    ID_COLUMNS,
    SCHEDULERS,
    Axis,
    SweepError,
    SweepPlan,
    SweepResult,
    SweepRun,
    execute,
    failed_row,
    parse_grid,
    plan,
    read_rows,
    run_one,
    sweep,
)
from .figures import failure_groups, parameter_label, summary_table, write_figures

__all__ = ["Axis", "SweepRun", "SweepPlan", "SweepResult", "SweepError", "parse_grid", "plan", "run_one", "sweep",
           "execute", "read_rows", "failed_row", "summary_table", "write_figures", "failure_groups", "parameter_label",
           "SCHEDULERS", "ID_COLUMNS"]
