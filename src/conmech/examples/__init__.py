"""Registered examples: the paper's examples, runnable from Python and from the CLI."""

from .registry import EXAMPLES, Example, ExampleOutput, MissingExtraError, get, names, register, run_example

__all__ = ["EXAMPLES", "Example", "ExampleOutput", "MissingExtraError", "get", "names", "register", "run_example"]
