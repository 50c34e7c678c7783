"""Runner ``pursuit_localization``: one box-sensor flight, the three methods' RMSE.

See :mod:`scenarios.pursuit_experiments`.
"""

from scenarios.pursuit_experiments import LocalizationConfig, localization_run

CONFIG = LocalizationConfig
run = localization_run
