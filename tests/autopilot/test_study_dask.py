"""quad-study on Dask: a real ``dask scheduler`` and ``dask worker`` on loopback, and a LocalCluster.

The same trials give the same results as on the local process pool (apart
from the wall-time fields), whichever worker ran them.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from autopilot.study.trials import deterministic
from tests.autopilot.test_study import run_cli, store_results

pytestmark = pytest.mark.e2e  # real processes (see pyproject's markers)

WAIT_S = 120.0  # wall-clock bound of every wait (imports and numba caches on a loaded machine)
# both controllers, a calm and a tossed point: four trials (each sent to a worker as its own chunk)
SWEEP = ["toss", "--controller", "lqg,sdre", "--scales", "0,6", "--trials-per-point", "1", "--duration", "2",
         "--no-progress"]  # fmt: skip


def _dask_cli() -> list[str]:
    exe = Path(sys.executable).with_name("dask")
    if not exe.exists():
        pytest.skip(f"the dask command is not installed next to {sys.executable}")
    return [str(exe)]


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A scheduler on an ephemeral loopback port and one single-threaded worker; its address."""
    work = tmp_path_factory.mktemp("dask")
    sched_file = work / "scheduler.json"
    procs = []
    try:
        procs.append(subprocess.Popen(
            [*_dask_cli(), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(sched_file)],
            stdout=subprocess.DEVNULL, stderr=open(work / "scheduler.log", "w"), cwd=work))  # fmt: skip
        deadline = time.monotonic() + WAIT_S
        while not sched_file.exists() or not sched_file.read_text().strip():
            assert procs[0].poll() is None, (work / "scheduler.log").read_text()
            assert time.monotonic() < deadline, "the dask scheduler did not start"
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written in one go, but give it a moment to be complete
        address = json.loads(sched_file.read_text())["address"]
        procs.append(subprocess.Popen(
            [*_dask_cli(), "worker", "--scheduler-file", str(sched_file), "--nworkers", "1", "--nthreads", "1",
             "--host", "127.0.0.1", "--no-dashboard", "--local-directory", str(work)],
            stdout=subprocess.DEVNULL, stderr=open(work / "worker.log", "w"), cwd=work))  # fmt: skip
        yield address
    finally:
        for proc in reversed(procs):
            _stop(proc)


def _run(args, out: Path, capsys) -> tuple[dict, dict]:
    """``quad-study ARGS`` in this process (the cluster's scheduler and workers are the real processes)."""
    code, summary, err = run_cli([*args, "--out", str(out)], capsys)
    assert code == 0, err
    return summary, {k: deterministic(v) for k, v in store_results(out).items()}


def test_a_dask_cluster_and_a_local_cluster_give_the_process_pool_s_results(dask_cluster, tmp_path, capsys):
    pool_summary, pool = _run([*SWEEP, "--workers", "2"], tmp_path / "pool", capsys)
    remote_summary, remote = _run([*SWEEP, "--dask", dask_cluster], tmp_path / "remote", capsys)
    local_summary, local = _run([*SWEEP, "--dask", "local", "--workers", "2"], tmp_path / "local", capsys)
    assert len(pool) == 4
    assert len({v["worst_altitude_loss_m"] for v in pool.values()}) > 1  # not four copies of one flight
    assert remote == pool and local == pool
    assert remote_summary["limits"] == pool_summary["limits"] == local_summary["limits"]
    assert remote_summary["machine"]["backend"] == f"Dask cluster at {dask_cluster}"
    assert local_summary["machine"]["backend"] == "Dask LocalCluster, 2 single-threaded workers"
    assert remote_summary["run"]["computed"] == 4
    # the report says where it ran and how to rerun it there
    assert f"--dask {dask_cluster}" in (tmp_path / "remote" / "report.md").read_text()


def test_an_unreachable_scheduler_is_a_named_error(tmp_path, monkeypatch, capsys):
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    from autopilot.study import cli, execution

    monkeypatch.setattr(execution, "DASK_CONNECT_TIMEOUT_S", 2.0)
    out = tmp_path / "out"
    assert cli.main(["roa", "--angles", "0", "--trials-per-point", "1", "--dask", f"tcp://127.0.0.1:{port}",
                     "--out", str(out), "--json"]) == 2  # fmt: skip
