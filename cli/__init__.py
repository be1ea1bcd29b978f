"""The ``fdiv`` command line (import package ``tabular_fdiv_cli``)."""

from .app import app, main

__all__ = ["app", "main"]
