"""Scenario runners: one ``run(config, ctx) -> RunOutcome`` per kind of scenario.

Each runner takes its configuration dataclass (the type of its ``config`` argument) and a
:class:`~scenarios.runner.RunContext`, and is registered by ``"module:function"`` in
:data:`scenarios.registry.RUNNERS`; scenario files in ``scenarios/library/`` name it.
"""
