"""SIL sweeps on a real Dask cluster (hil.scale.dask_sweep): the 1,000-case Table 2 Monte
Carlo on a LocalCluster of two workers gives the local pool's results, and a worker
killed mid-sweep loses no case."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest

from hil.scale.dask_sweep import ClusterError, batch_size, make_executor, parse_address
from hil.sil_sweep import run_sweep_sil
from hil.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[2]
TABLE2_MC = ROOT / "scenarios" / "sweeps" / "table2_mass_mc.toml"

def _same(a: dict[str, Any], b: dict[str, Any]) -> None:
    """The pass matrix and every measurement of every case, bit for bit."""
    assert a["cases"] == b["cases"]
    assert a["matrix"] == b["matrix"]
    assert a["measurements"] == b["measurements"]
    assert (a["passed"], a["failed"], a["errors"]) == (b["passed"], b["failed"], b["errors"])


@pytest.fixture(scope="module")
def local_reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    sd = load_sweep(TABLE2_MC)
    return run_sweep_sil(sd, tmp_path_factory.mktemp("local"), 2)


def test_table2_monte_carlo_on_two_dask_workers_equals_local_pool(
        local_reference: dict[str, Any], tmp_path: Path) -> None:
    sd = load_sweep(TABLE2_MC)
    assert len(sd.cases) == 1000
    out = tmp_path / "dask"
    s = run_sweep_sil(sd, out, executor=make_executor("local:2"), case_dirs=True)
    _same(local_reference, s)
    assert s["executor"] == "dask" and s["workers"] == 2 and s["worker_threads"] == 2
    assert s["batches"] * s["batch_cases"] >= 1000 > (s["batches"] - 1) * s["batch_cases"]
    # the case folders came back to the client's --out
    c = sd.cases[123]
    row = json.loads((out / c.name / "summary.json").read_text())
    assert row["values"] == c.values and row["mode"] == "sil"
    assert json.loads((out / "sweep.json").read_text())["matrix"] == local_reference["matrix"]


def test_killed_worker_loses_no_case(local_reference: dict[str, Any], tmp_path: Path) -> None:
    """SIGKILL one of the two workers once a fifth of the cases are back: the nanny starts
    a new one, Dask runs the dead worker's batches elsewhere, sweep.json counts them."""
    from distributed import Client, LocalCluster

    sd = load_sweep(TABLE2_MC)
    sd.cases = sd.cases[:300]
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        pids = client.run(os.getpid)
        victim = next(iter(pids.values()))
        killed = threading.Event()

        def progress(done: int, _text: str) -> None:
            if done >= 60 and not killed.is_set():
                killed.set()
                os.kill(victim, signal.SIGKILL)

        ex = make_executor(cluster.scheduler_address, batch=10)
        s = run_sweep_sil(sd, tmp_path, progress=progress, executor=ex)
    assert killed.is_set()
    # at least the one killed (on a loaded machine the scheduler may also drop a worker
    # that missed its heartbeats: lost as well, and its cases retried too)
    assert s["workers_lost"] >= 1, s
    assert s["retried_batches"] >= 1 and s["retried_cases"] >= 10, s
    assert not [r for r in s["matrix"] if r["verdict"] == "MISSING"]
    ref = dict(local_reference)
    ref["matrix"] = local_reference["matrix"][:300]
    names = {r["case"] for r in ref["matrix"]}
    ref["measurements"] = {k: v for k, v in local_reference["measurements"].items()
                           if k in names}
    ref["cases"] = 300
    ref["passed"] = sum(1 for r in ref["matrix"] if r["verdict"] == "PASS")
    ref["failed"] = sum(1 for r in ref["matrix"] if r["verdict"] == "FAIL")
    ref["errors"] = 300 - ref["passed"] - ref["failed"]
    _same(ref, s)


def test_batches_cover_a_second_and_balance_the_workers() -> None:
    assert batch_size(1000, 2, 36_000) == 28  # ~1 s of ~1 us ticks
    assert batch_size(40, 2, 36_000) == 5  # 4 batches per thread first
    assert batch_size(10, 64, 10_000_000) == 1


@pytest.mark.parametrize("address, problem", [
    ("local:0", "1 to 256"), ("local:x", "1 to 256"), ("tcp://a b", "not a scheduler")])
def test_bad_cluster_addresses_are_named(address: str, problem: str) -> None:
    with pytest.raises(ClusterError, match=problem) as e:
        parse_address(address)
    assert address in str(e.value)


def test_unreachable_scheduler_is_a_message_not_a_traceback(tmp_path: Path) -> None:
    """Nothing listens on port 1: exit 2, the address named, no sweep.json half-written."""
    out, err = tmp_path / "stdout", tmp_path / "stderr"
    with out.open("w") as fo, err.open("w") as fe:
        rc = subprocess.call([sys.executable, "-m", "hil.cli", "sweep", str(TABLE2_MC),
                              "--mode", "sil", "--out", str(tmp_path / "o"),
                              "--cluster", "tcp://127.0.0.1:1"], stdout=fo, stderr=fe)
    text = err.read_text()
    assert rc == 2, text
    assert "tcp://127.0.0.1:1" in text and "no Dask scheduler" in text
    assert "Traceback" not in text
    assert not (tmp_path / "o" / "sweep.json").exists()


def test_failed_cases_traces_land_where_asked(tmp_path: Path) -> None:
    """--traces failed: by default the workers send the case folders back under --out;
    with traces_to, the workers write them into that (shared) folder instead."""
    base = (ROOT / "scenarios" / "paper" / "table1" / "base.toml").as_posix()
    f = tmp_path / "mc.toml"
    f.write_text(f'[scenario]\nbase = "{base}"\nname = "mc"\nduration_s = 0.3\n'
                 '[[specs]]\nname = "overshoot"\nkind = "overshoot"\nsignal = "force_true_n"\n'
                 'expected = "ideal"\nmax_pct = 1.0\n'  # Table 1 overshoots ~47 %: fails
                 '[sweep]\nkind = "grid"\n[[sweep.params]]\nkey = "firmware.mass_rfob_kg"\n'
                 'values = [0.8, 1.0, 1.2]\n')
    sd = load_sweep(f)
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster):
        out = tmp_path / "client"
        s = run_sweep_sil(sd, out, traces="failed",
                          executor=make_executor(cluster.scheduler_address))
        assert s["failed"] == 3 and s["case_dirs"] == str(out), s
        for c in sd.cases:
            assert (out / c.name / "trace.mcap").stat().st_size > 0
            assert json.loads((out / c.name / "summary.json").read_text())["mode"] == "sil"
        shared, out2 = tmp_path / "shared", tmp_path / "client2"
        s2 = run_sweep_sil(sd, out2, traces="failed",
                           executor=make_executor(cluster.scheduler_address, traces_to=shared))
    assert s2["case_dirs"] == str(shared) and s2["matrix"] == s["matrix"]
    assert sorted(p.parent.name for p in shared.glob("*/trace.mcap")) == [
        c.name for c in sd.cases]
    assert not list(out2.glob("case_*"))  # only sweep.json on the client
    assert (out2 / "sweep.json").exists()
