"""Shared fixtures: an isolated ROS 2 domain per test, and process helpers."""
import itertools
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
_counter = itertools.count()


def _domain_id() -> int:
    """A ROS domain for one test: 101–200, split between the pytest-xdist workers so that two
    workers never pick the same one (domains below 101 are left to tests that set their own)."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    k = int(worker[2:]) if worker[2:].isdigit() else 0
    n = max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
    span = 100 // n
    return 101 + (k % n) * span + (os.getpid() * 13 + next(_counter) * 7) % span


@pytest.fixture
def ros_env(tmp_path):
    """Environment for child processes: own ROS_DOMAIN_ID, localhost-only discovery, own log dir."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(_domain_id())
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_LOG_DIR"] = str(tmp_path / "ros_log")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def start(args, env, stdout=subprocess.PIPE, **kw):
    """Start a child Python process (``python -m ...`` or a script); output to pipes by default."""
    return subprocess.Popen([sys.executable, *args], env=env, cwd=ROOT,
                            stdout=stdout, stderr=subprocess.PIPE, text=True, **kw)


def stop(proc, timeout=10.0):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.communicate()
