"""MkDocs hook: the environment in which the tutorials' code blocks run when the site is built.

The tutorials' ``console`` and ``python`` blocks marked ``exec="on"`` are run by the ``markdown-exec`` plugin
(a failing block is a warning, so ``mkdocs build --strict`` fails).  Here the ``fdiv`` beside the Python that
runs MkDocs comes first on ``PATH`` (a build from a virtual environment that is not activated finds it), and
the rich tables print at 100 columns without colour, the same on every machine.
"""

from __future__ import annotations

import os
import sys
from typing import Any


def on_config(config: Any) -> Any:
    os.environ["PATH"] = os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", "")
    os.environ.update(COLUMNS="100", NO_COLOR="1", TERM="dumb")
    return config
