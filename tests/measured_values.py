"""pytest plugin: what the validation tests measured, stored for docs/validation.md.

A validation test records values with the ``measured`` fixture; run with
``--measured FILE`` (docs/results/regenerate.py job "validation") the session
writes every recorded value, keyed by test id, with the machine and commit, and
docs/validation.md quotes that file. Without the option the values are dropped:
the assertions are the test. A failed run writes nothing, so the stored file
stays the last passing run's. Loaded by tests/conftest.py.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest


def pytest_addoption(parser):
    parser.addoption("--measured", default=None, metavar="FILE",
                     help="write the values the validation tests measured to FILE (JSON; docs/validation.md)")


def pytest_configure(config):
    config.measured_values = {}


@pytest.fixture
def measured(request):
    """``measured(name=value, ...)``: record values this test measured (floats, ints or lists of them)."""
    store = request.config.measured_values.setdefault(request.node.nodeid, {})

    def record(**values):
        for k, v in values.items():
            if isinstance(v, (bool, str)):
                store[k] = v
            elif np.issubdtype(np.asarray(v).dtype, np.integer):
                store[k] = np.asarray(v).tolist()
            else:  # seven significant digits: what a table quotes, without the last bits' noise
                a = np.asarray(v, dtype=float)
                store[k] = np.vectorize(lambda x: float(f"{x:.7g}"), otypes=[float])(a).tolist()

    return record


def pytest_sessionfinish(session, exitstatus):
    path = session.config.getoption("--measured")
    if not path:
        return
    if exitstatus != 0:
        print(f"\n--measured: the run failed (exit status {int(exitstatus)}); {path} not written")
        return
    from bridge.bench.machine import provenance

    where = provenance()
    where["command"] = "python -m pytest " + " ".join(sys.argv[1:])
    values = {k: v for k, v in sorted(session.config.measured_values.items()) if v}
    with open(path, "w") as f:
        json.dump({"provenance": where, "measured": values}, f, indent=1)
