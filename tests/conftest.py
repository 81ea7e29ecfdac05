"""Test-session settings shared by every test module."""
import shutil

import pytest

JAVA_MISSING_REASON = "HermiT needs a Java runtime (make system-deps installs one): java is not on the PATH"


def pytest_configure(config):
    config.addinivalue_line("markers", "java: reasons with HermiT, which needs a Java runtime "
                            "(skipped without one)")
    config.addinivalue_line("markers", "sweep: a long scenario sweep over robots and seeds, not in "
                            "make test (make test-sweep runs them: pytest -m sweep)")


def pytest_collection_modifyitems(config, items):
    if shutil.which("java") is None:
        skip = pytest.mark.skip(reason=JAVA_MISSING_REASON)
        for item in items:
            if "java" in item.keywords:
                item.add_marker(skip)


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    """A reasoner cache of the test module's own: HermiT runs there at least once."""
    return tmp_path_factory.mktemp("kb-cache")


@pytest.fixture(autouse=True, scope="session")
def _private_user_layer(tmp_path_factory):
    """The user knowledge-base layer of the tests is an empty temporary directory, never
    the user's own (``robohow kb add`` writes there).  The reasoner cache stays shared: it
    is keyed by the files' contents."""
    mp = pytest.MonkeyPatch()
    mp.setenv("ROBOHOW_KB", str(tmp_path_factory.mktemp("user_kb_layer")))
    yield
    mp.undo()
