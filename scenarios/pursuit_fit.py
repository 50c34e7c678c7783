"""Runner ``pursuit_fit``: fit the filters' free parameters.

See :mod:`scenarios.pursuit_experiments`.
"""

from scenarios.pursuit_experiments import FitConfig, fit_run

CONFIG = FitConfig
run = fit_run
