"""Metrics shared by scenario runners and commands.

Tracker and localisation scores and trajectory errors, computed the same way on simulated and
real data.
"""
