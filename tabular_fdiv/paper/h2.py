"""H2 (section 6.1): sample estimates against the truth for every policy of a class."""

from __future__ import annotations

from ..estimation import H2Result, _normalise as normalise, h2_experiment, h2_summary  # moved here next

__all__ = ["H2Result", "h2_experiment", "h2_summary", "normalise"]
