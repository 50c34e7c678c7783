"""Optional heavy dependencies, imported where they are used, with an install hint when absent.

Open3D (TSDF fusion, the odometry baseline) and Ray (the ``ray`` sweep backend) are extras of
the install, not requirements: most of the testbed never needs them, and importing them costs
seconds. Each use site keeps its plain, lazy ``import`` statement (so type checkers still see the
module) inside :func:`require`, which turns a missing package into a
:class:`~algorithms.errors.MissingDependencyError` naming the package, what needs it and the
``pip install`` line of its extra.

Examples
--------
>>> with require("open3d", extra="recon", purpose="TSDF fusion"):   # doctest: +SKIP
...     import open3d as o3d
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from algorithms.errors import MissingDependencyError

__all__ = ["DISTRIBUTION", "require"]

#: The name of the testbed's distribution, as ``pip install`` spells it.
DISTRIBUTION = "vismon-testbed"


@contextmanager
def require(module: str, *, extra: str, purpose: str) -> Iterator[None]:
    """Run the ``import`` of an optional ``module`` and name its extra if it is missing.

    Parameters
    ----------
    module : str
        Top-level name of the package the block imports, e.g. ``"open3d"``.
    extra : str
        The extra of the testbed's install that provides it, e.g. ``"recon"``.
    purpose : str
        What needs it, completing "<module> is needed for ...".

    Raises
    ------
    MissingDependencyError
        If the block's import fails because ``module`` (or one of its submodules) is not
        installed: "open3d is needed for TSDF fusion; install it with pip install
        'vismon-testbed[recon]'". If ``module`` is there but fails to load (a dependency of its
        own missing, a broken binary), the message says so and quotes the original error.
        Either way the ``ImportError`` is chained as the cause.
    """
    try:
        yield
    except ImportError as exc:
        hint = f"install it with pip install '{DISTRIBUTION}[{extra}]'"
        missing = exc.name or ""
        if isinstance(exc, ModuleNotFoundError) and (missing == module
                                                     or missing.startswith(module + ".")):
            raise MissingDependencyError(f"{module} is needed for {purpose}; {hint}") from exc
        raise MissingDependencyError(f"{module} is needed for {purpose}, and importing it "
                                     f"failed: {exc}; check the install ({hint})") from exc
