"""A real two-node cluster on this machine: ``ray start --head`` and a second ``ray start``
joining it, both on 127.0.0.1 with one CPU each, in this test's own session directory.  The
tiny sweep runs on it through ``--address`` and must equal the in-process run.  Both nodes run
with ``--block`` so that ending the two processes this test started (by their pid) stops
their Ray processes too; ``ray stop`` would stop every Ray on the machine."""

import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import pytest

from backend.batch.executor import Executor, ExecutorConfig
from backend.batch.store import read_table
from backend.batch.sweep import run_sweep

from .support import SINGLE, outcome_rows, tiny

RAY = str(Path(sys.executable).with_name("ray"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def node(*args: str, temp: str) -> subprocess.Popen[bytes]:
    ports = ["--dashboard-agent-listen-port", str(free_port()), "--dashboard-agent-grpc-port",
             str(free_port()), "--runtime-env-agent-port", str(free_port()),
             "--metrics-export-port", str(free_port())]  # fmt: skip
    cmd = [RAY, "start", "--block", "--num-cpus=1", "--num-gpus=0", "--node-ip-address=127.0.0.1",
           "--disable-usage-stats", *ports, *args]  # fmt: skip
    log = Path(temp) / f"node-{len(list(Path(temp).glob('node-*')))}.log"
    with log.open("w") as fh:  # the child keeps its own copy of the descriptor
        return subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)


def wait_for_port(port: int, proc: subprocess.Popen[bytes], seconds: float = 90.0) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        assert proc.poll() is None, "the head node exited"
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise AssertionError(f"the head never listened on {port}")


def stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()  # ray start --block stops its node's processes on SIGTERM
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture
def two_nodes() -> Iterator[str]:
    temp = tempfile.mkdtemp(prefix="ray2", dir="/tmp")
    port = free_port()
    procs: list[subprocess.Popen[bytes]] = []
    try:
        procs.append(node("--head", f"--port={port}", "--include-dashboard=false",
                          f"--temp-dir={temp}", temp=temp))  # fmt: skip
        wait_for_port(port, procs[0])
        procs.append(node(f"--address=127.0.0.1:{port}", temp=temp))
        yield f"127.0.0.1:{port}"
    finally:
        for proc in reversed(procs):
            stop(proc)
        shutil.rmtree(temp, ignore_errors=True)


def alive_nodes(ray: ModuleType) -> int:
    return sum(bool(n["Alive"]) for n in ray.nodes())


@pytest.mark.slow
@pytest.mark.timeout(300)  # two Ray nodes start in ~20 s quiet; far longer on a busy machine
def test_a_sweep_on_two_nodes_equals_the_in_process_one(two_nodes: str, tmp_path: Path) -> None:
    spec = tiny(4, SINGLE)
    with Executor(ExecutorConfig(workers=1)) as inproc:
        run_sweep(spec, tmp_path / "one", inproc, progress=False)
    with Executor(ExecutorConfig(workers=None, address=two_nodes)) as ex:
        import ray

        deadline = time.monotonic() + 90
        while alive_nodes(ray) < 2 and time.monotonic() < deadline:
            time.sleep(0.5)  # the second node registers with the head
        assert ex.mode == "cluster" and alive_nodes(ray) == 2 and ex.cpus == 2
        run_sweep(spec, tmp_path / "two", ex, progress=False)
    assert outcome_rows(read_table(tmp_path / "two")) == outcome_rows(read_table(tmp_path / "one"))
