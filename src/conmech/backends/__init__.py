"""Backends that build ``ConstrainedSystem`` objects from other libraries' models."""
