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
