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
    if isinstance(env, RosEnv):
        env.procs.append(proc)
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
