"""Options of the test suite, and the hypothesis profile of the tier being run.

The default run (``python -m pytest``, ``-m 'not slow'`` from pyproject.toml) is the fast tier: hypothesis
loads the ``fast`` profile, a tenth of the examples (``tests.strategies.examples`` scales the tests that ask for
more than hypothesis's default). A run whose ``-m`` selects the slow tests (the README's full command, ``-m "slow
or not slow"``, or ``-m slow``) loads the ``full`` profile: every example.
"""

from hypothesis import settings

from .strategies import FULL_EXAMPLES

settings.register_profile("full", max_examples=FULL_EXAMPLES)
settings.register_profile("fast", max_examples=FULL_EXAMPLES // 10)


def pytest_addoption(parser):
    parser.addoption("--soak-seconds", type=float, default=100.0,
                     help="how long tests/test_server.py's soak loads the live server (default 100 s; longer by hand)")


class _Marks(dict):
    """The marks a slow test has, for evaluating a ``-m`` expression: ``slow`` and nothing else."""

    def __missing__(self, name: str) -> bool:
        return name == "slow"


def runs_slow_tests(markexpr: str) -> bool:
    """Whether ``-m markexpr`` selects a test marked slow (and/or/not over mark names; empty: everything)."""
    return not markexpr.strip() or bool(eval(markexpr, {"__builtins__": {}}, _Marks()))


def pytest_sessionstart(session):
    """Before any worker starts (in the one process without xdist): numba's kernels compiled or loaded once, so
    that the workers load them from the cache rather than compile them all at once on a fresh clone (a cold
    first step took 18 s; two workers compiling together can outlast a runtime call's 30 s)."""
    if not hasattr(session.config, "workerinput"):
        from finegrain.sim.warm import warm_kernels

        warm_kernels()


def pytest_configure(config):
    settings.load_profile("full" if runs_slow_tests(config.getoption("markexpr") or "") else "fast")
