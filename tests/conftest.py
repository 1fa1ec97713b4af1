"""Under CI (CI=true), a skipped test is a failure: a missing install step must not hide behind a green run.

The browser, rumoca, Dask, do-mpc, valgrind and engine tests skip where their tool is missing, which is
right on a developer's machine and wrong in CI, where .ci/run installs every one of them.
"""

import os

import pytest


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if os.environ.get("CI") == "true" and report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"skipped under CI=true, which must not happen: {reason}"
