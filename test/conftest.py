"""Shared fixtures: `ros_graph` starts real processes in an isolated ROS domain; `script_cleanup`
stops the launch scripts a test started."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

os.environ.setdefault('MUJOCO_GL', 'egl')
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

from helpers.launch_script import Script  # noqa: E402
from helpers.ros_graph import RosGraph, release_domains  # noqa: E402
from helpers.schedule import spread  # noqa: E402
from softarm_control.ros.runtime import use_large_frame_transport  # noqa: E402
from softarm_control.ros.shared_memory import remove_stale  # noqa: E402

# The test process (its probe) and every process it starts carry full-size camera frames.
use_large_frame_transport()

# Two noisy cores: per-example deadlines would make property tests flaky, not stricter.
settings.register_profile('softarm', deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile('softarm')


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """On several xdist workers, the `heavy` tests first and spread over the workers' shares
    (test/helpers/schedule.py); one after the other, the files' order."""
    workers = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1'))
    costs = [m.args[0] if (m := item.get_closest_marker('heavy')) else None for item in items]
    items[:] = spread(items, costs, workers)


@pytest.fixture(autouse=True)
def _domains_given_back():
    """The ROS domains a test claimed are free again after it (this fixture is set up first,
    so it is torn down last, after the fixtures that stop the test's processes)."""
    yield
    release_domains()


@pytest.fixture
def ros_graph(tmp_path: Path):
    """A RosGraph for one test; every process it started is stopped at teardown.

    Like the launch scripts, it first removes the shared memory that processes killed by
    earlier tests left behind (softarm_control.ros.shared_memory)."""
    remove_stale()
    graph = RosGraph(tmp_path / 'logs')
    try:
        yield graph
    finally:
        graph.close()


@pytest.fixture
def script_cleanup():
    """Append the launch Scripts a test starts; each is stopped (process group) at teardown."""
    started: list[Script] = []
    yield started
    for s in started:
        s.kill()
