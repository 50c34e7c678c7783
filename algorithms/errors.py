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
    """A result could not be computed from the data.

    Estimators do not raise it: they return a falsy :class:`~algorithms.results.FitFailure`.
    It is left to the helpers whose result has no room for one; each says why it raises.
    """


class MissingDependencyError(TestbedError, ImportError):
    """An optional package (an extra of the install) is needed and not installed.

    Raised by :func:`algorithms.optional.require`; the message names the package, what needs it
    and the ``pip install`` line of the extra that provides it. An ``ImportError`` too, so code
    that falls back when an import fails keeps working.
    """
