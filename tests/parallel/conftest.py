"""A Ray cluster on this machine for the Ray tests: a head and one worker node of one CPU each.

Started with ``ray start`` in a session of its own (so it is stopped by its process group, never with a machine-wide
``ray stop`` that would end other users' Ray processes), with a token made for the test (Ray 2.61's token
authentication) and no dashboard. Ray's servers listen on every interface whatever ``--node-ip-address`` says
(Ray turns 127.0.0.1 into the node's address); the token is what keeps others out. Skipped when Ray is not
installed (``pip install -e '.[cluster]'``).
"""

from __future__ import annotations

import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

HERE = Path(__file__).parent
TASK_MODULE = "dying_task"
# One token for every cluster of this test session: the Ray driver keeps the first token it read for the life of
# the process, so a second module's cluster made with a new token refused it (InvalidAuthToken).
SESSION_TOKEN = secrets.token_hex(32)


@dataclass
class RayCluster:
    address: str
    marker: Path  # created by the first worker of the dying task that kills itself


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ray_start(args: list[str], env: dict) -> int:
    """Run ``ray start ARGS`` in a new session; returns its process group (the cluster processes it leaves)."""
    ray = str(Path(sys.executable).with_name("ray"))
    proc = subprocess.Popen(
        [ray, "start", *args],
        env=env,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    out, _ = proc.communicate(timeout=180)
    if proc.returncode != 0:
        raise RuntimeError(f"ray start {' '.join(args)} failed:\n{out}")
    return proc.pid


def _stop(groups: list[int]) -> None:
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for group in groups:
            try:
                os.killpg(group, sig)
            except ProcessLookupError:
                pass
        time.sleep(2.0)


@pytest.fixture(scope="module")
def ray_cluster():
    ray = pytest.importorskip("ray", reason="Ray is not installed: pip install -e '.[cluster]'")
    # Short: Ray's socket paths under it must stay within the 107 characters of a Unix socket name.
    temp = Path(tempfile.mkdtemp(prefix="buds-ray-", dir="/tmp"))
    marker = temp / "died"
    saved = {k: os.environ.get(k) for k in ("RAY_AUTH_TOKEN", "RAY_USAGE_STATS_ENABLED")}
    os.environ.update(RAY_AUTH_TOKEN=SESSION_TOKEN, RAY_USAGE_STATS_ENABLED="0")  # this process: the driver
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    env.update(BUDS_TASK_MODULES=TASK_MODULE, BUDS_TEST_DIE_MARKER=str(marker))  # the cluster's workers only
    env.setdefault("MUJOCO_GL", "egl")
    port = _free_port()
    groups: list[int] = []
    try:
        groups.append(
            _ray_start(
                [
                    "--head",
                    "--node-ip-address",
                    "127.0.0.1",
                    f"--port={port}",
                    "--num-cpus=1",
                    "--num-gpus=0",
                    "--include-dashboard=false",
                    f"--ray-client-server-port={_free_port()}",
                    f"--temp-dir={temp}",
                    "--disable-usage-stats",
                ],
                env,
            )
        )
        groups.append(_ray_start([f"--address=127.0.0.1:{port}", "--num-cpus=1", "--num-gpus=0"], env))
        yield RayCluster(address=f"127.0.0.1:{port}", marker=marker)
    finally:
        if ray.is_initialized():
            ray.shutdown()
        _stop(groups)
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        shutil.rmtree(temp, ignore_errors=True)
