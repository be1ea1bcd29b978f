"""``python -m tabular_fdiv``: the ``fdiv`` command line, for an environment whose scripts are not on PATH.

An entry point, not a library module: nothing imports it, so it may reach the CLI at the top of the layers.
"""

from tabular_fdiv_cli.app import main

if __name__ == "__main__":
    main()
