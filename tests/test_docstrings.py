"""Every public callable of ``conmech`` documents each of its parameters (python-control's
docstring test, kept cheap: the parameter name must appear in the docstring)."""

import inspect

import pytest

import conmech as cm


def _signature(obj):
    try:
        return inspect.signature(obj)
    except (TypeError, ValueError):  # exception classes without an __init__ of their own
        return None


PUBLIC = [name for name in cm.__all__ if callable(getattr(cm, name)) and _signature(getattr(cm, name)) is not None]


@pytest.mark.parametrize("name", PUBLIC)
def test_public_parameters_are_documented(name):
    obj = getattr(cm, name)
    sig = _signature(obj)
    doc = inspect.getdoc(obj) or ""
    assert doc.strip(), f"{name} has no docstring"
    missing = [p for p in sig.parameters if not p.startswith("_") and p not in ("self", "args", "kwargs")
               and p not in doc]
    assert not missing, f"{name}: parameters {missing} are not in its docstring"


#: Modules whose docstring ``Examples`` run as doctests (the main public functions).
DOCTEST_MODULES = ["conmech.dynamics.constrained", "conmech.geometry.projections", "conmech.simulation.simulator",
                   "conmech.control.hybrid", "conmech.compile", "conmech.sweep.core"]


@pytest.mark.parametrize("module", DOCTEST_MODULES)
def test_docstring_examples_run(module):
    import doctest
    import importlib

    mod = importlib.import_module(module)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.attempted > 0, f"{module} has no docstring examples"
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {module}"


def test_the_main_functions_have_examples():
    for name in ("constrained_dynamics", "projections", "simulate", "HybridPositionForceController"):
        assert ">>> " in (getattr(cm, name).__doc__ or ""), f"{name} has no Examples section"


def test_the_paraboloid_tutorial_runs_and_meets_what_its_page_says(tmp_path):
    """docs/tutorials/paraboloid.py: the position converges, the force error is at round-off,
    the mass stays on the surface, and the normal force is lambda |grad H| ~ 15.7 N."""
    import pathlib
    import runpy

    import numpy as np

    script = pathlib.Path(__file__).parents[1] / "docs" / "tutorials" / "paraboloid.py"
    ns = runpy.run_path(str(script))  # not as __main__: no printing
    res = ns["main"]()
    m = res.metrics()
    assert m["position_error_final"] < 1e-3 and m["force_error_final"] < 1e-8
    assert m["constraint_violation_max"] < 1e-12
    q = res.q[-1]
    assert res.lam[-1, 0] * np.sqrt(1 + q[0] ** 2 + q[1] ** 2) == pytest.approx(15.66, abs=0.02)
    # the page's scenario file is the same run (sin(w t + pi/2) for cos(w t): round-off apart)
    from conmech.examples import run_example

    out = run_example(str(script.with_suffix(".toml")), out=tmp_path / "run")
    again = out.results["main"]
    assert np.abs(again.q - res.q).max() < 1e-9 and np.abs(again.lam - res.lam).max() < 1e-6
    assert out.metrics["targets_passed"] == "3 of 3"
    assert {"scenario_response.png", "scenario_torques.png", "scenario.toml"} <= set(out.metrics["files"])


def test_every_example_has_a_documentation_page_with_its_figures():
    """docs/examples/NAME.md (docs/make_figures.py): its figures exist and it includes the shipped
    scenario file."""
    import pathlib
    import re

    from conmech.examples import names

    docs = pathlib.Path(__file__).parents[1] / "docs" / "examples"
    for name in names():
        page = docs / f"{name}.md"
        assert page.is_file(), f"no page for {name}: run python docs/make_figures.py {name}"
        text = page.read_text()
        figures = re.findall(r"\]\((figures/[^)]+)\)", text)
        assert figures and all((docs / f).is_file() for f in figures), name
        assert f"scenario/files/{name}.toml" in text
