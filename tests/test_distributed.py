"""Studies on a Dask distributed cluster: a real ``distributed.LocalCluster``
of two worker processes gives the local pool's results.csv, survives a worker killed
by pid, resumes after its client is killed, and refuses workers with other kernels.
Processes are found and ended by pid, never by name."""

from __future__ import annotations

import csv
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import spawn
from test_sweep_misuse import (
    BIG,
    BIG_POINTS,
    HANG_GUARD,
    _check_journal,
    _end,
    _start,
    _survivors,
    _wait_running,
)

from railhunt import sample, sweep
from railhunt.model import kernels, sourcehash
from railhunt.studies import distributed as rd
from railhunt.studies import journal

REPO = Path(__file__).resolve().parents[1]
# 160 6-DOF nonlinear points: a few seconds of work on two workers, in batches of 20
GRID = ["--vary", "Kpx=1e5:3e6:40", "--vary", "Csx=2e4:8e4:4", "--dof", "6",
        "--creep", "nonlinear", "--quiet"]
POINTS = 160
SMALL = ["--vary", "Kpx=4e5,8e5", "--dof", "6", "--creep", "linear", "--quiet"]


@pytest.fixture(scope="module")
def cluster():
    """(scheduler address, a client of the test's own) of two one-thread workers."""
    import distributed
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=rd.LOCAL_HTTP, env=rd.WORKER_ENV,
                                  silence_logs=logging.ERROR) as local, \
            distributed.Client(local, set_as_default=False) as client:
        yield local.scheduler_address, client


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """GRID's results.csv from the local pool."""
    out = tmp_path_factory.mktemp("local")
    assert sweep.main(GRID + ["--out", str(out), "--jobs", "2"]) == 0
    return (out / journal.RESULTS).read_bytes()


def _lines(path: Path) -> int:
    try:
        return path.read_text().count("\n")
    except FileNotFoundError:
        return 0


def _sweep_process(argv: list[str], out: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return spawn([sys.executable, "-m", "railhunt.sweep", *argv, "--out", str(out)], cwd=REPO,
                 env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                 start_new_session=True)


def _wait_lines(proc: subprocess.Popen, path: Path, n: int) -> None:
    deadline = time.monotonic() + HANG_GUARD
    while _lines(path) < n:
        assert proc.poll() is None, f"the sweep ended early: {proc.stderr.read()}"
        assert time.monotonic() < deadline, "the sweep did not start computing"
        time.sleep(0.01)


def test_a_local_sweep_does_not_import_dask(tmp_path):
    code = ("import sys; from railhunt import sweep; "
            f"rc = sweep.main({SMALL + ['--jobs', '2', '--out', str(tmp_path)]!r}); "
            "print(rc, [m for m in ('dask', 'distributed') if m in sys.modules])")
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                          text=True, env=dict(os.environ, PYTHONPATH=str(REPO)), check=True)
    assert done.stdout.splitlines()[-1] == "0 []"


def test_a_cluster_sweep_is_the_local_sweep(cluster, reference, tmp_path):
    address, _ = cluster
    assert sweep.main(GRID + ["--scheduler", address, "--out", str(tmp_path)]) == 0
    assert (tmp_path / journal.RESULTS).read_bytes() == reference
    record = json.loads((tmp_path / sweep.SPEC).read_text())["executor"]
    assert record == {"scheduler": address, "address": address, "workers": 2, "threads": 2}


def test_a_worker_killed_mid_sweep_has_its_points_recomputed(cluster, reference, tmp_path):
    address, client = cluster
    out = tmp_path / "out"
    proc = _sweep_process(GRID + ["--scheduler", address], out)
    try:
        _wait_lines(proc, out / journal.PARTIAL, 2)  # a batch is in: the workers are warm
        pids = client.run(os.getpid)
        busy = [w for w, keys in client.processing().items() if keys]
        assert busy, "no worker was computing"
        os.kill(pids[busy[0]], signal.SIGKILL)
        err = _end(proc)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, err
    assert _lines(out / journal.RESULTS) - 1 == POINTS  # the sweep had not finished before
    assert (out / journal.RESULTS).read_bytes() == reference
    client.wait_for_workers(2, timeout=HANG_GUARD)  # the nanny restarted it
    assert pids[busy[0]] not in client.run(os.getpid).values()


def test_a_killed_client_resumes_to_the_same_file(cluster, reference, tmp_path, capsys):
    address, _ = cluster
    out = tmp_path / "out"
    proc = _sweep_process(GRID + ["--scheduler", address], out)
    try:
        _wait_lines(proc, out / journal.PARTIAL, 3)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
    saved = _lines(out / journal.PARTIAL) - 1
    assert 2 <= saved < POINTS and not (out / journal.RESULTS).exists()
    loud = [a for a in GRID if a != "--quiet"]  # for the "resuming:" line
    assert sweep.main(loud + ["--scheduler", address, "--out", str(out), "--resume"]) == 0
    err = capsys.readouterr().err
    done = int(err.split("resuming: ")[1].split(" ")[0])
    assert saved <= done < POINTS  # the saved points were not recomputed
    assert (out / journal.RESULTS).read_bytes() == reference


def test_each_batch_checks_the_kernels_of_its_worker(cluster):
    address, client = cluster
    ours = kernels.manifest()["source_hash"]
    call = (sweep.Point(6, "linear", (4e5,)), ("Kpx",), {}, "curved", (10.0, 700.0))
    rows = client.submit(rd.run_batch, sweep.compute_point, [call], ours, pure=False).result()
    assert rows == [sweep.compute_point(*call)]
    other = "0" * 64
    found = client.submit(rd.run_batch, sweep.compute_point, [call], other, pure=False).result()
    assert isinstance(found, rd.KernelMismatch)
    assert found.worker in client.nthreads() and found.found == ours
    # the client side: the batch's answer ends the study with the worker's name
    executor = rd.Cluster(client, None, address, other)
    with pytest.raises(rd.RunError, match=f"worker {found.worker[:9]}.* has other kernels"):
        list(executor.unordered(sweep.compute_point, [call]))


def _other_checkout(root: Path) -> str:
    """A copy of this checkout whose derivation differs (and whose manifest says so, as
    after `make generate` there); its source hash."""
    for part in ("railhunt", "generated", "derivation"):
        shutil.copytree(REPO / part, root / part, ignore=shutil.ignore_patterns("__pycache__"))
    with open(root / "derivation" / "model.py", "a") as fh:
        fh.write("\n# changed in this worker's checkout\n")
    path = root / "generated" / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["source_hash"] = sourcehash.source_hash(root / "derivation")
    path.write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest["source_hash"]


def test_a_worker_with_other_kernels_is_named_and_nothing_is_written(tmp_path, capsys):
    import distributed
    other = _other_checkout(tmp_path / "checkout")
    assert other != kernels.manifest()["source_hash"]
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=rd.LOCAL_HTTP,
                                  silence_logs=logging.ERROR) as local, \
            distributed.Client(local, set_as_default=False) as client:
        worker = spawn(
            [sys.executable, "-m", "distributed.cli.dask_worker", local.scheduler_address,
             "--nthreads", "1", "--no-nanny", "--no-dashboard"], cwd=tmp_path / "checkout",
            env=dict(os.environ, PYTHONPATH=str(tmp_path / "checkout")),
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            client.wait_for_workers(2, timeout=HANG_GUARD)
            bad = [w for w, pid in client.run(os.getpid).items() if pid == worker.pid]
            out = tmp_path / "out"
            argv = SMALL + ["--scheduler", local.scheduler_address, "--out", str(out)]
            assert sweep.main(argv) == 2
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and err.startswith(f"error: worker {bad[0]} has other "
                                                           "kernels"), err
            assert f"{other[:12]} there" in err
            assert not out.exists()
        finally:
            worker.kill()
            worker.wait()


def test_an_unreachable_scheduler_is_one_line_and_writes_nothing(tmp_path, capsys,
                                                                 monkeypatch):
    monkeypatch.setattr(rd, "CONNECT_TIMEOUT", 1.0)  # s, not 5: the same path, sooner
    out = tmp_path / "out"
    assert sweep.main(SMALL + ["--scheduler", "tcp://127.0.0.1:1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == ("error: --scheduler tcp://127.0.0.1:1: cannot reach a Dask scheduler there "
                   f"(no answer within {rd.CONNECT_TIMEOUT:g} s)\n")
    assert not out.exists()


def test_a_sample_on_a_local_cluster_is_the_local_sample(tmp_path):
    argv = ["--n", "16", "--dist", "lam=uniform:0.05:0.4", "--dist", "Csx=lognormal:3e4:0.4",
            "--dof", "6", "--creep", "linear", "--threshold", "200", "--quiet"]
    assert sample.main(argv + ["--out", str(tmp_path / "pool")]) == 0
    assert sample.main(argv + ["--out", str(tmp_path / "dask"), "--scheduler", "local",
                               "--jobs", "2"]) == 0
    assert ((tmp_path / "dask" / journal.RESULTS).read_bytes()
            == (tmp_path / "pool" / journal.RESULTS).read_bytes())
    record = json.loads((tmp_path / "dask" / sample.RECORD).read_text())
    assert record["executor"]["scheduler"] == "local" and record["executor"]["workers"] == 2


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["Ctrl-C", "SIGKILL"])
def test_scheduler_local_leaves_no_worker_and_a_whole_journal(sig, tmp_path):
    out = tmp_path / "out"
    proc = _start(BIG + ["--scheduler", "local", "--jobs", "2"], out)
    procs = _wait_running(proc, out, workers=2)
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)  # a terminal's Ctrl-C reaches the workers too
    else:
        os.kill(proc.pid, sig)
    err = _end(proc)
    assert _survivors(procs) == []
    if sig == signal.SIGINT:
        assert proc.returncode == 130, err
        _check_journal(out / sweep.PARTIAL, err, BIG_POINTS)
        assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    else:
        assert proc.returncode == -signal.SIGKILL
        with open(out / sweep.PARTIAL, newline="") as fh:
            assert list(csv.DictReader(fh))


def test_batches_are_small_and_several_per_worker():
    assert rd.batch_size(160, 2) == 20  # 4 batches per worker
    assert rd.batch_size(10, 4) == 1
    assert rd.batch_size(1_000_000, 64) == rd.MAX_BATCH
