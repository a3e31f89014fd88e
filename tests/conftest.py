"""The options every Python test takes, as fixtures (tests/support/lasernet_testing.py has the
rest of the harness). ctest passes them (tests/CMakeLists.txt); by hand:

  /usr/bin/python3 -m pytest tests/method/eval_on_sim_test.py --bin build/tools --work /tmp/w

A run whose tests were all skipped (a CPU without a precision's instructions, a machine without
tmpfs) exits 77, which ctest reports as skipped (SKIP_RETURN_CODE)."""

import os
import platform

import pytest

SKIPPED = 77


def pytest_addoption(parser):
    group = parser.getgroup("lasernet")
    group.addoption("--bin", help="the build's tools folder (BUILD/tools; a cross build's emulated wrappers)")
    group.addoption("--work", help="a scratch folder for the test's files (default: pytest's temporary folder)")
    group.addoption("--arch", default=platform.machine(), help="the architecture the tools were built for")
    group.addoption("--dump", help="a test program that dumps what a parity test compares")
    group.addoption(
        "--emulated", action="store_true", help="the tools run under an emulator: longer timeouts, smaller scopes"
    )
    group.addoption(
        "--sanitized", action="store_true", help="the tools are built with sanitizers: smaller models and scopes"
    )


@pytest.fixture(scope="session")
def bin_dir(request):
    path = request.config.getoption("--bin")
    if not path:
        pytest.fail("this test runs a build's tools: give --bin BUILD/tools")
    return os.path.abspath(path)


@pytest.fixture(scope="session")
def work(request, tmp_path_factory):
    path = request.config.getoption("--work")
    return os.path.abspath(path) if path else str(tmp_path_factory.mktemp("work"))


@pytest.fixture
def arch(request):
    return request.config.getoption("--arch")


@pytest.fixture
def dump(request):
    path = request.config.getoption("--dump")
    if not path:
        pytest.fail("this test compares a dump program's output: give --dump PROGRAM")
    return path


@pytest.fixture
def emulated(request):
    return request.config.getoption("--emulated")


@pytest.fixture
def sanitized(request):
    return request.config.getoption("--sanitized")


def pytest_sessionfinish(session, exitstatus):
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is None or exitstatus != 0:
        return
    if reporter.stats.get("skipped") and not reporter.stats.get("passed"):
        session.exitstatus = SKIPPED
