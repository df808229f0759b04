"""ROS_DOMAIN_ID reservation keeps concurrent runs apart."""

from __future__ import annotations

import subprocess
import sys
import textwrap

from ebrake_bringup.domain import DOMAIN_RANGE, _try_hold, acquire_domain_id, reserve_domain_id


def test_leases_held_at_once_are_distinct():
    leases = [acquire_domain_id() for _ in range(10)]
    try:
        ids = [lease.domain_id for lease in leases]
        assert len(set(ids)) == len(ids)
        assert all(i in DOMAIN_RANGE for i in ids)
    finally:
        for lease in leases:
            lease.release()


def test_held_domain_cannot_be_taken_by_another_process():
    with reserve_domain_id() as lease:
        code = textwrap.dedent(f"""
            import sys
            from ebrake_bringup.domain import _try_hold
            sys.exit(0 if _try_hold({lease.domain_id}) is None else 1)
        """)
        assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_released_domain_is_free_again():
    with reserve_domain_id() as lease:
        domain = lease.domain_id
    sock = _try_hold(domain)
    assert sock is not None
    sock.close()


def test_env_isolates_discovery():
    with reserve_domain_id() as lease:
        env = lease.env({})
    assert env["ROS_DOMAIN_ID"] == str(lease.domain_id)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
