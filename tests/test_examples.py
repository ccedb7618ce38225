"""Every registered example, as a family (dm_control style): runs, files, determinism, drift."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

import conmech
import conmech as cm
from conmech.cli import main
from conmech.examples import get, names, run_example
from conmech.examples.registry import missing_extra
from conmech.examples.spherical_pendulum import initial_state
from conmech.models import spherical_pendulum

SHORT = 0.3
#: Examples whose end-to-end tests stay in the default (fast) run; the others are marked slow.
FAST_EXAMPLES = ("ellipse", "spherical-pendulum")


def _examples():
    return [pytest.param(n, marks=() if n in FAST_EXAMPLES else pytest.mark.slow)
            for n in names() if not n.endswith("-sweep")]


@pytest.mark.parametrize("name", _examples())
def test_example_runs_writes_files_and_is_deterministic(name, tmp_path):
    out = run_example(name, out=tmp_path, duration=SHORT, plot=True)
    assert (tmp_path / "metrics.json").exists() and (tmp_path / "timeseries.csv").exists()
    assert list(tmp_path.glob("*.png")), "no figure written"
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["example"] == name
    again = run_example(name, duration=SHORT)
    for label, res in out.results.items():
        assert np.array_equal(res.q, again.results[label].q)
        assert np.array_equal(res.lam, again.results[label].lam)
        if res.info["integrator"] == "engine":  # an external engine's soft contact: micrometres of gap
            assert res.constraint_violation.max() < 1e-4
        else:
            assert res.constraint_violation.max() < 1e-12
        assert res.t[-1] == pytest.approx(SHORT)


def test_registry_lists_the_paper_examples():
    assert {"spherical-pendulum", "ellipse", "ellipse-loop", "ellipse-mismatch", "ellipse-compare",
            "parallel-planar", "five-bar", "sphere-sliding", "sphere-rolling"} <= set(names())
    with pytest.raises(KeyError, match="unknown example 'nope'"):
        get("nope")


def test_ellipse_csv_has_the_documented_columns(tmp_path):
    run_example("ellipse", out=tmp_path, duration=0.05, plot=False)
    header = (tmp_path / "timeseries.csv").read_text().splitlines()[0].split(",")
    for col in ("t", "q0", "q1", "v0", "v1", "phi0", "phi_d0", "e0", "edot0", "lam0", "lam_d0", "lam_meas0",
                "tau0", "tau_pos0", "tau_force0", "h_viol"):
        assert col in header, col


def test_cli_list_run_version_and_errors(tmp_path, capsys):
    assert main(["list"]) == 0
    listed = capsys.readouterr().out
    assert "ellipse" in listed and "spherical-pendulum" in listed
    assert main(["run", "spherical-pendulum", "--out", str(tmp_path), "--duration", "0.05", "--no-plot"]) == 0
    assert (tmp_path / "metrics.json").exists() and not list(tmp_path.glob("*.png"))
    assert main(["run", "nope"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("conmech: error:") and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert main(["run", "ellipse", "--duration", "-1", "--out", str(tmp_path)]) == 1
    proc = subprocess.run([sys.executable, "-m", "conmech.cli", "--version"], capture_output=True, text=True)
    assert proc.returncode == 0 and conmech.__version__ in proc.stdout


def test_cli_checks_before_simulating(tmp_path, capsys, monkeypatch):
    """Bad output paths, too-short durations and missing extras fail at once with one line; a
    closed pipe is quiet; ``python -m conmech`` works; rounding of durations is reported."""
    from conmech.examples import registry

    afile = tmp_path / "a_file"
    afile.write_text("keep me")
    assert main(["run", "ellipse", "--out", str(afile), "--no-plot"]) == 1
    assert "is a file" in capsys.readouterr().err and afile.read_text() == "keep me"
    full = tmp_path / "full"
    full.mkdir()
    (full / "old.txt").write_text("x")
    assert main(["run", "spherical-pendulum", "--out", str(full), "--duration", "0.01", "--no-plot"]) == 1
    assert "--force" in capsys.readouterr().err
    assert main(["run", "spherical-pendulum", "--out", str(full), "--duration", "0.01", "--no-plot", "--force"]) == 0
    assert (full / "metrics.json").exists() and (full / "old.txt").exists()
    with pytest.raises(ValueError, match="shorter than one control period"):
        cm.simulate(spherical_pendulum(), None, *initial_state(), 1e-4)
    with pytest.warns(cm.TimingWarning, match="simulating 3 periods"):
        r = cm.simulate(spherical_pendulum(), None, *initial_state(), 0.0031)
    assert r.t.shape == (4,)
    monkeypatch.setitem(registry.OPTIONAL, "fake-arm", ("fakeextra", ("fakemod",)))
    assert main(["list"]) == 0
    assert "fake-arm" in capsys.readouterr().out
    assert main(["run", "fake-arm", "--out", str(tmp_path / "never")]) == 1
    err = capsys.readouterr().err
    assert "pip install 'conmech[fakeextra]'" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "never").exists()
    proc = subprocess.run(f"{sys.executable} -m conmech list | head -1", shell=True, capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.strip() and "Error" not in proc.stderr


@pytest.mark.parametrize("name", _examples())
def test_every_figure_axis_has_a_unit_and_no_offset_notation(name, tmp_path, monkeypatch):
    """Each axis of each figure an example writes is labelled ``... [unit]`` and its tick labels
    are plain numbers (matplotlib's offset notation would show lambda_d = 2 N as 0)."""
    import importlib

    import matplotlib

    matplotlib.use("Agg")
    from conmech.examples import plotting

    seen = []

    def checking_save(fig, path):
        out = plotting.save(fig, path)  # the project's save (turns the offsets off) ...
        for ax in fig.axes:  # ... then every drawn axis is inspected
            if not ax.has_data():
                continue
            labels = [ax.get_xlabel(), ax.get_ylabel()] + ([ax.get_zlabel()] if hasattr(ax, "get_zlabel") else [])
            for lab in labels:
                seen.append((path.name, ax.get_title(), lab))
            for axis in (ax.xaxis, ax.yaxis):
                assert axis.get_offset_text().get_text() == "", (path.name, ax.get_title())
        return out

    if missing := missing_extra(name):
        pytest.skip(missing)
    import pkgutil

    import conmech.examples

    for info in pkgutil.iter_modules(conmech.examples.__path__):  # every example module that saves figures
        try:
            m = importlib.import_module(f"conmech.examples.{info.name}")
        except ImportError:
            continue
        if info.name != "plotting" and hasattr(m, "save"):
            monkeypatch.setattr(m, "save", checking_save)
    run_example(name, out=tmp_path, duration=0.2)
    assert seen, "no figure was drawn"
    unlabelled = [s for s in seen if not re.search(r"\[[^\]]+\]", s[2])]
    assert not unlabelled, unlabelled


@pytest.mark.parametrize("fmt", ["csv", "npz"])
def test_report_redraws_the_figures_of_a_saved_run(fmt, tmp_path, capsys):
    """`conmech report DIR` redraws from the saved files alone: the same figure files, and the
    timeseries read back (decimated with --every) are what the run wrote."""
    out = tmp_path / "run"
    assert main(["run", "sphere-rolling", "--out", str(out), "--duration", "0.5", "--format", fmt,
                 "--every", "5"]) == 0
    pngs = sorted(p.name for p in out.glob("*.png"))
    meta = json.loads((out / "metrics.json").read_text())
    assert meta["runs"] == {"main": f"timeseries.{fmt}"} and meta["timeseries_every"] == 5
    back = cm.simulation.SimulationResult.load(out / f"timeseries.{fmt}")
    assert back.t.shape == (101,) and back.t[1] == pytest.approx(0.005)  # 501 samples, every 5th
    for p in out.glob("*.png"):
        p.unlink()
    capsys.readouterr()
    assert main(["report", str(out)]) == 0
    assert sorted(p.name for p in out.glob("*.png")) == pngs and "redrew" in capsys.readouterr().out
    assert main(["report", str(tmp_path / "nothing")]) == 1
    assert "holds no metrics.json" in capsys.readouterr().err


def test_metrics_carry_units_and_targets_with_pass_fail(tmp_path, capsys):
    """metrics.json: a unit for every headline figure, the example's targets judged; the CLI
    prints the units and names a missed target (0.3 s is too short for the ellipse to converge)."""
    assert main(["run", "ellipse", "--out", str(tmp_path), "--duration", "0.3", "--no-plot"]) == 0
    m = json.loads((tmp_path / "metrics.json").read_text())
    for key in ("simulated_time", "wall_time_total", "constraint_violation_max", "position_error_final",
                "force_error_final", "eq22_relative_deviation"):
        assert key in m["units"], key
    assert m["units"]["constraint_violation_max"] == "m^2" and m["units"]["force_error_final"] == "N/m"  # A = (x, 4y)
    t = m["targets"]["position_error_final"]
    assert t["target"] == "<= 0.001" and t["unit"] == "m" and t["pass"] == (t["value"] <= 1e-3)
    assert m["targets"]["constraint_violation_max"]["pass"] is True
    out = capsys.readouterr().out
    assert "position_error_final" in out and " m\n" in out and "targets met:" in out
    assert ("missed: position_error_final" in out) == (not t["pass"])


def test_project_initial_flag_projects_instead_of_refusing(tmp_path, capsys):
    """`--project-initial` (run_example(project_initial=True), or the scenario key
    simulation.project_initial) makes every simulate() of the run project an initial state off
    the constraints; without it the run is refused."""
    q0, v0 = initial_state()
    f = tmp_path / "off.toml"
    f.write_text(f"""name = "off-start"
duration = 0.05
[system]
model = "spherical-pendulum"
q0 = {(q0 * 1.01).tolist()}   # 1 % off the sphere
v0 = {v0.tolist()}
[controller]
kind = "none"
""")
    assert main(["run", str(f), "--out", str(tmp_path / "a"), "--no-plot"]) == 1
    assert "InitialStateError" in capsys.readouterr().err
    assert main(["run", str(f), "--out", str(tmp_path / "b"), "--no-plot", "--project-initial"]) == 0
    for out in (run_example(str(f), project_initial=True),
                run_example(str(f), overrides=["simulation.project_initial=true"])):
        proj = out.results["main"].info["initial_projection"]
        assert proj["residual_before"] > 1e-3 and out.results["main"].constraint_violation.max() < 1e-12
    with cm.simulation.projecting_initial_states():
        assert cm.simulate(spherical_pendulum(), None, initial_state()[0] * 1.01, initial_state()[1],
                           0.01).info["initial_projection"]["q_change_max"] > 0
