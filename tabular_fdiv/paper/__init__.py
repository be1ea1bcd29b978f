"""Everything that exists only to reproduce *Imitation Learning as f-Divergence Minimization*.

Its experiments (the control-noise sweep, H2, H3, the illustrative
experiments, the appendix studies), the claims as typed records (the
record and registry in :mod:`.claims`, one record per table row in
:mod:`.rows`), ``reproduce``, the paper's figures.  The general
modules of :mod:`tabular_fdiv` never import this package (a test enforces it).
"""
