"""Exception hierarchy shared by the whole testbed.

Every error the testbed raises on purpose derives from :class:`TestbedError`, so a caller can catch
the testbed's own complaints without hiding programming errors. Messages name the offending field,
file or key and the expected form.
"""

from __future__ import annotations


class TestbedError(Exception):
    """Base class of every error raised on purpose by the testbed."""

    __test__ = False  # not a pytest test class despite the name


class ValidationError(TestbedError, ValueError):
    """A record or parameter was given a value of the wrong shape, type or range."""


class EstimationFailure(TestbedError):
    """An estimator was asked to return a result it could not compute."""
