"""Analyses over a problem: evaluation, optima and certificates, bounds and their checks, estimation, learning.

Each module imports the core (``mdp``, ``policy``, ``occupancy``, ``trajectory``,
``divergences``) and the problem record, never :mod:`tabular_fdiv.paper` or the CLI.
"""
