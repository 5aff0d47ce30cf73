"""Shared test set-up: loopback-only ROS 2 discovery and a test-private DDS domain."""

import os
import pathlib
import sys

from hypothesis import HealthCheck, settings
import pytest

# Set before any test imports rclpy: loopback discovery, a domain no other run uses.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(10 + os.getpid() % 90))
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')

DATA_DIR = pathlib.Path(__file__).parent / 'data'

# Property tests draw the same inputs on every run and write no example database.
settings.register_profile('vibes', derandomize=True, database=None, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.data_too_large])
settings.load_profile('vibes')


@pytest.fixture(scope='session')
def data_dir():
    """Folder of the small real recordings shipped with the tests."""
    return DATA_DIR


@pytest.fixture(scope='session')
def evt3_trigger_bag():
    """The real 1280x720 EVT 3.0 recording with external triggers (rosbag2, sqlite3)."""
    return DATA_DIR / 'test_data_evt3_trigger'


#: Real recordings and traces from other projects, beside the project (not in a user's clone).
SHARED_DATA = pathlib.Path(__file__).resolve().parents[2] / 'shared' / 'data'


@pytest.fixture(scope='session')
def shared_data():
    """The folder ../shared/data; tests that need it skip where it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f'{SHARED_DATA} is absent: the shared real recordings are not beside this '
                    'clone')
    return SHARED_DATA


@pytest.fixture
def hide_package(monkeypatch):
    """Return ``hide(package)``: for this test, importing ``package`` fails as if not installed."""
    def hide(package):
        loaded = [name for name in sys.modules
                  if name == package or name.startswith(f'{package}.')]
        # None in sys.modules makes every import of that name raise ModuleNotFoundError
        for name in {*loaded, package, f'{package}.msg'}:
            monkeypatch.setitem(sys.modules, name, None)
    return hide
