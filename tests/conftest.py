"""Options of the test suite."""


def pytest_addoption(parser):
    parser.addoption("--soak-seconds", type=float, default=100.0,
                     help="how long tests/test_soak.py loads the live server (default 100 s; longer by hand)")
