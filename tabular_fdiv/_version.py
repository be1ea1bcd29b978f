"""The one source of the package's version: pyproject.toml reads it (``[tool.setuptools.dynamic]``),
``tabular_fdiv.__version__`` and ``fdiv --version`` print it."""

__version__ = "0.1.0"
