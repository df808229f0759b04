"""The campaign engine on a real Dask LocalCluster (2 worker processes): faults, resume, no loss, no duplicates."""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path

import psutil
import pytest
import yaml

from ebrake_bringup.campaign.engine import pending, run_pending, start_client
from ebrake_bringup.campaign.landing import run_in_process
from ebrake_bringup.campaign.spec import default_context, parse_spec
from ebrake_bringup.campaign.store import ResultStore
from ebrake_estimator.artifact import DEFAULT_ARTIFACT

CONTEXT = default_context(DEFAULT_ARTIFACT)
RUN_CONTEXT = {**CONTEXT, "model": str(DEFAULT_ARTIFACT), "code_commit": "test"}


@pytest.fixture(scope="module")
def client():
    client, cluster = start_client(None, 2, dashboard=":0")
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def _campaign(tmp_path: Path, **fields):
    doc = {"scenarios": ["Wet"], "policies": ["oracle"], "seeds": [0, 1, 2, 3, 4, 5],
           "constants": {"touchdown_speed": 30.0}}  # fmt: skip
    doc.update(fields)
    return parse_spec(doc, tmp_path, CONTEXT)


def test_workers_run_one_thread_each(client):
    info = client.run(lambda: {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")})
    assert len(info) == 2
    assert all(v == {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"} for v in info.values())
    assert all(w["nthreads"] == 1 for w in client.scheduler_info()["workers"].values())


def test_killed_worker_loses_only_its_running_landings_which_are_retried(client, tmp_path):
    campaign = _campaign(tmp_path)
    store = ResultStore(tmp_path / "out")
    killed: dict[str, object] = {}

    def kill_a_busy_worker(row: dict) -> None:
        if killed:
            return
        busy = {w: keys for w, keys in client.processing().items() if keys}
        address, keys = next(iter(busy.items()))
        pid = client.run(os.getpid, workers=[address])[address]
        killed.update(pid=pid, keys={k.split("-", 1)[1] for k in keys})
        psutil.Process(pid).kill()

    todo = pending(campaign, store)
    stats = run_pending(client, campaign, store, todo, RUN_CONTEXT, progress=False, flush_s=0.0,
                        on_row=kill_a_busy_worker)  # fmt: skip
    assert killed["keys"], "the killed worker was running nothing"
    rows = store.rows()
    counts = Counter((r["key"], r["runner"]) for r in rows)
    assert sorted(counts) == sorted((x.key, "in_process") for x in campaign.landings)
    assert set(counts.values()) == {1}, "a landing was written twice"
    assert stats.lost == 0 and all(r["status"] == "ok" for r in rows)
    by_key = {r["key"]: r for r in rows}
    for key in killed["keys"]:
        assert not by_key[key]["worker"].endswith(f":{killed['pid']}")
    # The retried landing is the landing: equal to a run in this process.
    key = sorted(killed["keys"])[0]
    landing = next(x for x in campaign.landings if x.key == key)
    assert by_key[key]["stopping_distance"] == run_in_process(landing, str(DEFAULT_ARTIFACT)).landing.stopping_distance
    assert pending(campaign, store) == []


def test_rerun_skips_written_landings_and_a_failing_landing_is_a_row(client, tmp_path):
    runway = tmp_path / "mine.yaml"
    runway.write_text(yaml.safe_dump({"name": "Mine", "segments": [{"start": 0.0, "surface": "wet"}]}))
    campaign = _campaign(tmp_path, scenarios=["Wet", "mine.yaml"], seeds=[0, 1])
    store = ResultStore(tmp_path / "out")
    first = pending(campaign, store)[:2]
    run_pending(client, campaign, store, first, RUN_CONTEXT, progress=False)
    rest = pending(campaign, store)
    assert [x.key for x, _ in rest] == [x.key for x in campaign.landings[2:]]
    # The user file changes after the spec was expanded: its landings fail, the others run.
    runway.write_text(yaml.safe_dump({"name": "Mine", "segments": [{"start": 0.0, "surface": "snow"}]}))
    stats = run_pending(client, campaign, store, rest, RUN_CONTEXT, progress=False)
    assert stats.failed == 2 and stats.lost == 0
    merged = store.merge()
    assert [r["key"] for r in merged] == sorted(x.key for x in campaign.landings)
    status = {r["scenario"]: set() for r in merged}
    for r in merged:
        status[r["scenario"]].add(r["status"])
    assert status == {"Wet": {"ok"}, "Mine": {"failed"}}
    assert all("changed since the campaign was expanded" in r["error"] for r in merged if r["status"] == "failed")
    assert pending(campaign, store) == []
    assert [x.key for x, _ in pending(campaign, store, retry_failed=True)] == [x.key for x in campaign.landings[2:]]
    assert stats.worker_peak_rss and all(v > 0 for v in stats.worker_peak_rss.values())
