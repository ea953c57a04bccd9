"""The test session ends without the interpreter's teardown once pytest has reported and written
its cache: see cosim.master.exit_without_teardown (the FMUs' embedded interpreter)."""
import pytest

from cosim.master import exit_without_teardown


def pytest_sessionfinish(session):
    session.config.stash[_SESSION] = session


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    session = config.stash.get(_SESSION, None)
    if session is not None:
        exit_without_teardown(int(session.exitstatus))


_SESSION = pytest.StashKey()
