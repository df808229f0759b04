"""scripts/bench_campaign.py ceiling: its argument check, and one process's share run and timed."""

from __future__ import annotations

import subprocess
import sys

import bench_campaign


def test_the_ceiling_refuses_fewer_units_than_two_processes_can_share(tmp_path):
    done = subprocess.run([sys.executable, bench_campaign.__file__, "ceiling", "--landings", "1", "--out",
                           str(tmp_path)], capture_output=True, text=True, timeout=60)  # fmt: skip
    assert done.returncode == 2 and "--landings and --spins must be >= 2" in done.stderr
    assert not any(tmp_path.iterdir())


def test_a_share_of_landings_reports_a_span_and_the_cpu_time_inside_it():
    start, end, cpu = bench_campaign._ceiling_share(("landing", "Dry", [0]))
    # One landing takes a fraction of a second here; its CPU time cannot exceed the span it ran in by much
    # (one thread of numpy work, BLAS helpers pinned or idle).
    assert 0.0 < cpu and start < end and cpu <= 1.5 * (end - start)
