"""Everything that exists only to reproduce *Imitation Learning as f-Divergence Minimization*.

Its experiments (the control-noise sweep, H2, H3, the illustrative
experiments), the claims and ``reproduce``, the paper's figures.  The general
modules of :mod:`tabular_fdiv` never import this package (a test enforces it).
"""
