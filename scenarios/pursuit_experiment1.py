"""Runner ``pursuit_experiment1``: the chapter's Experiment I.

See :mod:`scenarios.pursuit_experiments`.
"""

from scenarios.pursuit_experiments import Experiment1Config, experiment1_run

CONFIG = Experiment1Config
run = experiment1_run
