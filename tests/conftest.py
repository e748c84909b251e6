"""Compile the kernels once, before any test, under the warm-up's lock on the numba
cache: the test workers (``-n 2``) and the processes the tests start then load them
from the cache instead of each compiling the same kernels at the same time."""

import pytest


@pytest.fixture(scope="session", autouse=True)
def _kernels_compiled():
    from hlcreep.workflow.warmup import warm_up

    warm_up()
