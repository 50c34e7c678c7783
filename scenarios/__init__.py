"""Declarative scenarios and their runners.

Runners wire source -> algorithm -> metrics -> report; the ``testbed`` command line runs them.
Scenario files live in ``scenarios/library/``.
"""
