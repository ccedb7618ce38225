"""Sweeps (conmech.sweep, ``conmech sweep``): the plan, rows equal to direct runs, failures as rows,
resuming, seeds, the Dask LocalCluster of two worker processes, the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("distributed")
pd = pytest.importorskip("pandas")

from conmech.cli import main  # noqa: E402
from conmech.examples import run_example  # noqa: E402
from conmech.scenario import ScenarioError, builtin, builtin_sweep_names  # noqa: E402
from conmech.sweep import SweepError, parse_grid, plan, sweep  # noqa: E402

D = 0.3  # s: short ellipse runs (0.1 s wall each once compiled)
BAD = "task.start=5.0"  # outside the ellipse x-chart's domain (x < 1): the run fails in its chart


def _metrics(row):
    skip = {"wall_time", "cpu_time", "worker", "real_time_factor", "wall_time_total", "warnings"}
    return {k: v for k, v in row.items() if k not in skip and k != "units"}


def test_parse_grid_forms_and_errors():
    assert parse_grid("controller.kp=5, 20,80").values == (5, 20, 80)
    assert parse_grid("plant.kind=conmech,mujoco").values == ("conmech", "mujoco")
    assert parse_grid("control.period=0.001:0.004:4").values == (0.001, 0.002, 0.003, 0.004)
    assert parse_grid('task.start=[[0.1], [0.5]]').values == ([0.1], [0.5])
    for bad, match in (("controller.kp", "KEY=V1"), ("controller.kp=1:2", "START:STOP:COUNT"),
                       ("controller.kp=1:2:1", "COUNT must be an integer >= 2"),
                       ("controller.kp=a:2:3", "not a number"),
                       ("controller.kp=[1, 2", "not a TOML array"), ("controller.kp=", "no values")):
        with pytest.raises(SweepError, match=match):
            parse_grid(bad)
    with pytest.raises(ScenarioError, match="not a dotted key"):
        parse_grid("controller kp=1,2")


@pytest.mark.filterwarnings("ignore:ellipse. the seeds change nothing")
def test_plan_is_the_product_validated_before_anything_runs():
    with pytest.warns(UserWarning, match="the seeds change nothing here"):  # the ellipse draws nothing random
        p = plan("ellipse", ["controller.kp=25,100", "controller.kv=10,20,30"], seeds=2, seed_start=5, duration=D,
                 cases=[("paper", []), ("stiff integral", ["controller.ki=4.0"])])
    assert len(p.runs) == 2 * 2 * 3 * 2 and p.parameters == ["case", "controller.kp", "controller.kv"]
    assert p.seeds == (5, 6) and p.seed_keys == ("seed",)
    assert len({r.run_id for r in p.runs}) == len(p.runs)
    again = plan("ellipse", ["controller.kp=25,100", "controller.kv=10,20,30"], seeds=2, seed_start=5, duration=D,
                 cases=[("paper", []), ("stiff integral", ["controller.ki=4.0"])], overrides=["task.offset_spread=0"])
    assert [r.run_id for r in again.runs] != [r.run_id for r in p.runs]  # another scenario, other ids
    again = plan("ellipse", ["controller.kp=25.0,100", "controller.kv=10,20,30.0"], seeds=2, seed_start=5,
                 duration=D, cases=[("paper", []), ("stiff integral", ["controller.ki=4"])])
    assert [r.run_id for r in again.runs] == [r.run_id for r in p.runs]  # content-addressed: 25 == 25.0
    assert p.runs[-1].overrides == ("controller.ki=4.0", "controller.kp=100", "controller.kv=30", "seed=6")
    # a bad key or value fails at plan time, naming it (and the case)
    with pytest.raises(ScenarioError, match="controller.kpp is not used by example 'ellipse'"):
        plan("ellipse", ["controller.kpp=1,2"])
    with pytest.raises(ScenarioError, match=r"case 'neg': --set controller.kv=-1: controller.kv = -1: must be >= 0"):
        plan("ellipse", cases=[("neg", ["controller.kv=-1"])])
    with pytest.raises(SweepError, match="seeds must be a positive integer"):
        plan("ellipse", seeds=0)
    with pytest.raises(SweepError, match="same scenario"):
        plan("ellipse", ["controller.kp=25,25"])
    with pytest.raises(SweepError, match="case names must differ"):
        plan("ellipse", cases=[("a", []), ("a", ["controller.kp=1"])])
    with pytest.raises(ScenarioError, match=r"--grid controller.kv=-1: controller.kv = -1: must be >= 0"):
        plan("ellipse", ["controller.kv=1,-1"])
    with pytest.raises(SweepError, match="the seeds are given with --seeds N"):
        plan("ellipse", ["seed=1,2"])
    with pytest.raises(SweepError, match="grid must be a list, got the string"):
        plan("ellipse", "controller.kp=1,2")
    with pytest.raises(SweepError, match=r"each case must be \(name, \[overrides\]\)"):
        plan("ellipse", cases=[("a", "controller.kp=1")])


def test_the_shipped_sweep_file_plans_its_runs():
    assert "ur5-sphere-mujoco-sweep" in builtin_sweep_names()
    sc = builtin("ur5-sphere-mujoco-sweep")
    spec = sc.table("sweep")
    assert len(spec["cases"]) == 19 and spec["seeds"] == 3
    pytest.importorskip("mujoco")
    p = plan("ur5-sphere-mujoco-sweep")
    assert len(p.runs) == 19 * 2 * 3 and p.seed_keys == ("seed", "sensor.seed")
    assert "sweep" not in p.scenario.to_dict()  # the runs' scenario is the file without [sweep]
    # an axis given here replaces the file's axis of the same key
    assert len(plan("ur5-sphere-mujoco-sweep", ["controller.kind=hybrid"]).runs) == 19 * 3


def test_serial_sweep_rows_equal_direct_runs_and_failures_are_rows(tmp_path):
    res = sweep("ellipse", ["controller.kp=25,100"], cases=[("ok", []), ("off the chart", [BAD])], duration=D,
                scheduler="serial", out=tmp_path, plot=False)
    assert [(r["case"], r["controller.kp"], r["status"]) for r in res.rows] == [
        ("ok", 25, "ok"), ("ok", 100, "ok"), ("off the chart", 25, "failed"), ("off the chart", 100, "failed")]
    assert all(r["error"].startswith("ChartDomainError") and "x < 1" in r["error"] for r in res.failed)
    # each row is the full run: its figures are those of run_example with the same overrides
    direct = run_example("ellipse", duration=D, overrides=["controller.kp=100"]).metrics
    row = res.rows[1]
    for k in ("position_error_final", "force_error_rms_last_half", "constraint_violation_max",
              "eq22_relative_deviation"):
        assert row[k] == direct[k], k
    assert row["target.position_error_final"] == direct["targets"]["position_error_final"]["pass"]
    assert res.units["position_error_final"] == "m"
    # the folder: streamed rows, the two tables (equal), the plan
    table = pd.read_csv(tmp_path / "table.csv")
    parquet = pd.read_parquet(tmp_path / "table.parquet")
    assert list(table["status"]) == ["ok", "ok", "failed", "failed"] and list(parquet.columns) == list(table.columns)
    np.testing.assert_array_equal(table["position_error_final"].to_numpy(), parquet["position_error_final"].to_numpy())
    manifest = json.loads((tmp_path / "sweep.json").read_text())
    assert [r["run_id"] for r in manifest["runs"]] == [r["run_id"] for r in res.rows]
    assert "2 of 4 runs failed." in (tmp_path / "summary.md").read_text()


def test_a_rerun_skips_finished_runs_and_retries_failed_ones_on_request(tmp_path):
    grid = ["controller.kp=25,100"]
    cases = [("ok", []), ("off the chart", [BAD])]
    first = sweep("ellipse", grid, cases=cases, duration=D, scheduler="serial", out=tmp_path, plot=False)
    again = sweep("ellipse", grid, cases=cases, duration=D, scheduler="serial", out=tmp_path, plot=False)
    assert again.info["skipped"] == 4 and again.info["executor"] == "nothing to run"
    assert [_metrics(r) for r in again.rows] == [_metrics(r) for r in first.rows]
    retried = sweep("ellipse", grid, cases=cases, duration=D, scheduler="serial", out=tmp_path, plot=False,
                    retry_failed=True)
    assert retried.info["skipped"] == 2 and len(retried.rows) == 4
    # a larger grid into the same folder runs only the new points
    more = sweep("ellipse", ["controller.kp=25,100,400"], cases=cases, duration=D, scheduler="serial", out=tmp_path,
                 plot=False)
    assert more.info["skipped"] == 4 and len(more.rows) == 6
    # a re-run with other case names labels the stored rows as the new plan does
    renamed = sweep("ellipse", grid, cases=[("fine", []), ("bad start", [BAD])], duration=D, scheduler="serial",
                    out=tmp_path, plot=False)
    assert renamed.info["skipped"] == 4 and [r["case"] for r in renamed.rows] == ["fine"] * 2 + ["bad start"] * 2
    # a folder that is not a sweep's is refused before anything runs
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(SweepError, match="not a sweep's folder"):
        sweep("ellipse", grid, duration=D, scheduler="serial", out=other)
    assert (other / "notes.txt").read_text() == "mine"
    # so is bad input, before the folder is made
    for kwargs, match in (({"workers": 0}, "--workers must be a positive integer"),
                          ({"grid": ["controller.kpp=1,2"]}, "controller.kpp is not used")):
        with pytest.raises((SweepError, ScenarioError), match=match):
            sweep("ellipse", **{"grid": grid, **kwargs}, duration=D, out=tmp_path / "never")
        assert not (tmp_path / "never").exists()


def test_a_grid_of_mixed_values_is_one_column_type_in_both_tables(tmp_path):
    """A vector key given as a list and as a number: one text column (its TOML), in CSV and Parquet."""
    res = sweep("ellipse", ["task.offset_spread=[[0.05], 0.02]"], seeds=2, duration=D, scheduler="serial",
                out=tmp_path, plot=True)
    assert [r["task.offset_spread"] for r in res.rows] == ["[0.05]", "[0.05]", "0.02", "0.02"]
    parquet = pd.read_parquet(tmp_path / "table.parquet")
    assert list(parquet["task.offset_spread"]) == ["[0.05]", "[0.05]", "0.02", "0.02"]
    assert "sweep_metrics.png" in res.files and not res.failed


def test_seeds_draw_the_initial_error_and_the_same_seed_repeats_bitwise():
    res = sweep("ellipse", seeds=3, duration=D, scheduler="serial", plot=False,
                overrides=["task.offset_spread=[0.05]"])
    errs = [r["position_error_max"] for r in res.rows]
    assert [r["seed"] for r in res.rows] == [0, 1, 2] and len(set(errs)) == 3
    again = sweep("ellipse", seeds=3, duration=D, scheduler="serial", plot=False,
                  overrides=["task.offset_spread=[0.05]"])
    assert [r["position_error_max"] for r in again.rows] == errs
    # within the spread: |x(0) - 0.5| <= 0.05 m, the file's start
    x0 = [run_example("ellipse", duration=0.001, overrides=["task.offset_spread=[0.05]", f"seed={s}"])
          .results["main"].signals["phi"][0, 0] for s in (0, 1, 2)]
    assert all(abs(x - 0.5) <= 0.05 for x in x0) and len(set(x0)) == 3


@pytest.mark.slow
def test_a_local_cluster_of_two_worker_processes_gives_the_serial_rows(tmp_path):
    """A running cluster reached by its scheduler address (as one on several machines would be):
    the rows equal the serial loop's bit for bit, and both worker processes ran runs."""
    import logging
    import os

    from distributed import LocalCluster

    grid = ["controller.kp=25,100,400"]
    cases = [("ok", []), ("off the chart", [BAD])]
    serial = sweep("ellipse", grid, cases=cases, duration=D, scheduler="serial", plot=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster:
        res = sweep("ellipse", grid, cases=cases, duration=D, scheduler=cluster.scheduler_address, out=tmp_path,
                    plot=True, progress=True)
    assert res.info["workers"] == 2 and cluster.scheduler_address in res.info["executor"]
    assert [_metrics(r) for r in res.rows] == [_metrics(r) for r in serial.rows]  # bitwise, in plan order
    workers = {r["worker"] for r in res.rows}
    assert len(workers) == 2 and not any(w.endswith(f":{os.getpid()}") for w in workers)
    assert {"sweep_metrics.png", "sweep_failures.png", "summary.md", "table.parquet"} <= set(res.files)
    assert len(res.failed) == 3


def test_a_run_that_kills_its_worker_is_a_failed_row(tmp_path):
    """A run that takes its worker process down (a crash in compiled code, say) is a failed row;
    the sweep goes on."""
    import dask

    (tmp_path / "crash.py").write_text("import os\n\n\ndef model(**kw):\n    os._exit(3)\n")
    sc_path = tmp_path / "crash.toml"
    sc_path.write_text('name = "crash"\nduration = 0.01\n[system]\nmodel = "crash.py:model"\nq0 = [0.0]\n')
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        res = sweep(str(sc_path), cases=[("a", []), ("b", ["duration=0.02"])], workers=1, plot=False,
                    out=tmp_path / "out")
    assert [r["status"] for r in res.rows] == ["failed", "failed"]
    assert all(r["error"].startswith("worker lost: KilledWorker") for r in res.rows)
    # their times are unknown: null in rows.jsonl (standard JSON), NaN in the table
    for line in (tmp_path / "out" / "rows.jsonl").read_text().splitlines():
        row = json.loads(line, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
        assert row["wall_time"] is None
    assert pd.read_csv(tmp_path / "out" / "table.csv")["wall_time"].isna().all()


def test_cli_sweep_writes_the_folder_and_counts_failures_in_its_exit_status(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["sweep", "ellipse", "--grid", "controller.kp=25,100", "--duration", str(D), "--scheduler", "serial",
                 "--out", str(out), "--no-plot"]) == 0
    text = capsys.readouterr().out
    assert "2 of 2 runs completed, 0 failed" in text and (out / "table.csv").is_file()
    assert main(["sweep", "ellipse", "--grid", "controller.kp=25,100", "--set", BAD, "--duration", str(D),
                 "--scheduler", "serial", "--out", str(tmp_path / "f"), "--no-plot"]) == 3
    captured = capsys.readouterr()
    assert "2 of 2 runs failed" in captured.err and "failed x2: ChartDomainError" in captured.out
    assert main(["sweep", "ellipse", "--grid", "controller.kp=1:2"]) == 1
    assert "error: SweepError: --grid 'controller.kp=1:2': write START:STOP:COUNT" in capsys.readouterr().err
    assert main(["sweep", "ellipse", "--grid", "controller.kp=25,100", "--seeds", "2", "--dry-run"]) == 0
    assert capsys.readouterr().out.strip().endswith("4 runs")
    assert main(["sweep", "ellipse", "--scheduler", "udp://nowhere", "--out", str(tmp_path / "u")]) == 1
    assert "scheduler must be 'local', 'serial' or an address" in capsys.readouterr().err
    assert not (tmp_path / "u").exists()  # refused before anything was written


def test_summary_table_has_a_row_per_point_with_the_seeds_spread():
    from conmech.sweep import summary_table

    res = sweep("ellipse", ["controller.kp=25,100"], seeds=2, duration=D, scheduler="serial", plot=False,
                overrides=["task.offset_spread=[0.05]"], metrics=["position_error_final"])
    table = summary_table(res)
    rows = [line for line in table.splitlines() if line.startswith("| 25") or line.startswith("| 100")]
    assert len(rows) == 2 and all("2 / 2" in r and " ± " in r for r in rows)
    assert "position_error_final [m]" in table and "controller.kp [1/s^2]" in table
    v = [r["position_error_final"] for r in res.rows[:2]]
    assert f"{np.mean(v):.3g} ± {np.std(v, ddof=1):.2g}" in rows[0]
    assert math.isfinite(v[0])


def test_a_run_past_its_wall_time_budget_is_a_failed_row():
    """``timeout``: the run stops at the first control period past its budget (the other runs go
    on); the limit is the run's, over all its simulations."""
    import conmech as cm
    from conmech.simulation import wall_time_limit

    # 300 s simulated: the compiled closed loop runs the ellipse at about 100x real time on a 2-core VM
    res = sweep("ellipse", cases=[("long", ["duration=300.0"]), ("short", [f"duration={D}"])], timeout=0.5,
                scheduler="serial", plot=False)
    long, short = res.rows
    assert long["status"] == "failed" and long["error"].startswith("SimulationTimeout: the run passed its wall-time "
                                                                   "limit of 0.5 s at t = ")
    assert 0.5 <= long["wall_time"] < 5.0 and short["status"] == "ok"
    with pytest.raises(cm.SimulationTimeout) as info, wall_time_limit(0.2):
        run_example("ellipse", duration=300.0)
    assert 0.0 < info.value.time < 300.0 and info.value.limit == 0.2
    with pytest.raises(SweepError, match="--timeout must be a positive number"):
        plan("ellipse", timeout=0.0)


def test_non_finite_metrics_are_counted_not_shown_as_failures(tmp_path):
    """A run that completes with a NaN or infinite metric: its row is ``ok``, the summary counts the
    non-finite values apart, the figures draw the finite ones, and rows.jsonl stays standard JSON."""
    from conmech.sweep import summary_table, write_figures

    res = sweep("ellipse", ["controller.kp=25,100"], seeds=2, duration=D, scheduler="serial", plot=False,
                overrides=["task.offset_spread=[0.05]"], metrics=["position_error_final"], out=tmp_path)
    res.rows[0]["position_error_final"] = float("nan")
    res.rows[1]["position_error_final"] = float("inf")
    table = summary_table(res)
    assert "n/a (2 not finite)" in table and table.count("2 / 2") == 2
    assert any(line.strip().startswith("position_error_final") and line.endswith("(2 not finite)")
               for line in res.summary())
    files = write_figures(res, tmp_path)
    assert {f.name for f in files} == {"sweep_metrics.png", "sweep_failures.png"}
