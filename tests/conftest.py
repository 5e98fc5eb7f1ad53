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


class RosEnv(dict):
    """A child environment (a dict) that also lists the processes started with it (``track``)."""
    procs: list


def domain_env(log_dir) -> RosEnv:
    """Environment for child processes: own ROS_DOMAIN_ID, localhost-only discovery, own log dir."""
    env = RosEnv(os.environ)
    env.procs = []
    env["ROS_DOMAIN_ID"] = str(_domain_id())
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_LOG_DIR"] = str(log_dir)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def track(proc, env):
    """Remember ``proc`` with the environment it was started with, so that ``reap`` ends it."""
    procs = getattr(env, "procs", None)    # (not isinstance: pytest may import this file twice)
    if procs is not None:
        procs.append(proc)
    return proc


def reap(env):
    """End every tracked process of ``env`` still running (a failed test leaves no node behind
    to load the machine and talk on its domain); SIGTERM first, so a supervisor (``railvib up``,
    ``railvib run``) ends its children."""
    for p in getattr(env, "procs", ()):
        if p.poll() is None:
            p.terminate()
    for p in getattr(env, "procs", ()):
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


@pytest.fixture
def ros_env(tmp_path):
    """Environment for child processes: own ROS_DOMAIN_ID, localhost-only discovery, own log dir;
    the nodes a test started with it and left running are ended after the test."""
    env = domain_env(tmp_path / "ros_log")
    yield env
    reap(env)


def start(args, env, stdout=subprocess.PIPE, **kw):
    """Start a child Python process (``python -m ...`` or a script); output to pipes by default."""
    return track(subprocess.Popen([sys.executable, *args], env=env, cwd=ROOT,
                                  stdout=stdout, stderr=subprocess.PIPE, text=True, **kw), env)


def stop(proc, timeout=10.0):
    """SIGTERM (then SIGKILL after ``timeout`` s); its (stdout, stderr), also when read by
    ``tests.helpers.waits.watch``."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    out = getattr(proc, "output", None)
    if out is not None:
        out.join()
        return out.text()
    return proc.communicate()


#: The test files that take longest (seconds on the 2-core CI machine, 4 workers), run first: with
#: ``--dist loadfile`` a worker takes one file at a time in collection order, so a long file taken
#: last would keep the run going while the other workers idle (longest first balances the workers).
SLOW_FILES = ("test_demo.py", "test_axle_speed.py", "test_faults.py", "test_live_nodes.py", "test_recording.py",
              "test_report.py", "test_recorder_faults.py", "test_up.py", "test_seedlink.py", "test_simulator_node.py",
              "test_cli_errors.py", "test_acquisition_hardening.py", "test_two_hosts.py", "test_foxglove_layout.py",
              "test_world_driver.py", "test_run_node.py", "test_view.py")


def pytest_collection_modifyitems(session, config, items):
    """The files of SLOW_FILES first, in that order; the others after, as collected; the tests of
    a file keep their order."""
    rank = {name: i for i, name in enumerate(SLOW_FILES)}
    first = {}
    for i, item in enumerate(items):
        first.setdefault(item.path, i)
    items.sort(key=lambda it: (rank.get(it.path.name, len(rank)), first[it.path]))


@pytest.fixture(autouse=True, scope="session")
def _force_cache(tmp_path_factory):
    """The prediction intervals' force cache of the suite in its own folder, not the user's
    ~/.cache/railvib (railvib.prediction.uncertainty.cache_dir); the child processes inherit it."""
    old = os.environ.get("RAILVIB_CACHE_DIR")
    os.environ["RAILVIB_CACHE_DIR"] = str(tmp_path_factory.mktemp("railvib-cache"))
    yield
    if old is None:
        os.environ.pop("RAILVIB_CACHE_DIR", None)
    else:
        os.environ["RAILVIB_CACHE_DIR"] = old
