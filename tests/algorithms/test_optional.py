"""Optional dependencies: a missing package names its extra."""

import pytest

from algorithms.errors import MissingDependencyError, TestbedError
from algorithms.optional import require


def test_missing_package_names_the_extra():
    with pytest.raises(MissingDependencyError) as info:
        with require("no_such_pkg_xyz", extra="recon", purpose="TSDF fusion"):
            import no_such_pkg_xyz  # noqa: F401
    msg = str(info.value)
    assert msg == ("no_such_pkg_xyz is needed for TSDF fusion; install it with pip install "
                   "'vismon-testbed[recon]'")
    assert isinstance(info.value, TestbedError) and isinstance(info.value, ImportError)
    assert isinstance(info.value.__cause__, ModuleNotFoundError)


def test_a_broken_dependency_of_the_package_is_reported_as_such():
    with pytest.raises(MissingDependencyError, match="importing it failed: .*libfoo"):
        with require("open3d", extra="recon", purpose="TSDF fusion"):
            raise ModuleNotFoundError("No module named 'libfoo'", name="libfoo")


def test_an_installed_package_passes_through():
    with require("json", extra="none", purpose="testing"):
        import json
    assert json.dumps(1) == "1"
