def pytest_configure(config):
    config.addinivalue_line("markers", "slow: takes more than ~10 s on 2 cores (deselect with -m 'not slow')")
