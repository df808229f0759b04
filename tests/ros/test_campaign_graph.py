"""A campaign's graph landings: Dask tasks that run the real ROS graph, equal to their in-process twins."""

from __future__ import annotations

import pytest

from ebrake_bringup.campaign.engine import pending, run_pending, start_client
from ebrake_bringup.campaign.spec import default_context, parse_spec
from ebrake_bringup.campaign.store import ResultStore
from ebrake_estimator.artifact import DEFAULT_ARTIFACT


@pytest.mark.timeout(600)  # a LocalCluster start, then four node processes' start-up, then the roll twice
def test_graph_landing_as_a_dask_task_equals_its_in_process_twin(tmp_path):
    """Parameters by name reach every node (aircraft file, sim and controller parameters): the same bits."""
    context = default_context(DEFAULT_ARTIFACT)
    doc = {"scenarios": ["DW"], "policies": ["mlp"], "seeds": [2], "graph": {"count": 1},
           "constants": {"touchdown_speed": 22.0, "mass": 4400.0, "actuator.time_constant": 0.01,
                         "controller.sliding_mode.reaching_gain": 25.0}}  # fmt: skip
    campaign = parse_spec(doc, tmp_path, context)
    store = ResultStore(tmp_path / "out")
    todo = pending(campaign, store)
    assert [runner for _, runner in todo] == ["graph", "in_process"]
    client, cluster = start_client(None, 1, dashboard=":0")
    try:
        run_context = {**context, "model": str(DEFAULT_ARTIFACT), "code_commit": "test"}
        run_pending(client, campaign, store, todo, run_context, progress=False)
    finally:
        client.close()
        cluster.close()
    rows = {r["runner"]: r for r in store.merge()}
    assert rows["graph"]["status"] == "ok", rows["graph"]["error"]
    assert rows["graph"]["twin_equal"] is True
    assert rows["graph"]["stopping_distance"] == rows["in_process"]["stopping_distance"]
    assert rows["graph"]["steps"] == rows["in_process"]["steps"]
    # The parameters changed the landing: the default aircraft stops elsewhere.
    default = parse_spec({**doc, "constants": {"touchdown_speed": 22.0}, "graph": None}, tmp_path, context)
    assert default.landings[0].key != campaign.landings[0].key
