"""Test-session settings shared by every test module."""
import pytest


@pytest.fixture(autouse=True, scope="session")
def _private_user_layer(tmp_path_factory):
    """The user knowledge-base layer of the tests is an empty temporary directory, never
    the user's own (``robohow kb add`` writes there).  The reasoner cache stays shared: it
    is keyed by the files' contents."""
    mp = pytest.MonkeyPatch()
    mp.setenv("ROBOHOW_KB", str(tmp_path_factory.mktemp("user_kb_layer")))
    yield
    mp.undo()
