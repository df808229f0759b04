"""Reserve a ROS_DOMAIN_ID for one run so concurrent runs on a machine never share one.

The reservation is a TCP socket bound on loopback to a port derived from the
domain ID, held for as long as the lease lives (the scheme of ROS's
domain_coordinator): the kernel, not a lock file, guarantees exclusivity, and a
crashed holder releases its ID automatically.
"""

from __future__ import annotations

import os
import random
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

PORT_BASE = 22119
"""Reservation port of domain 0 (domain_coordinator's base); domain d holds PORT_BASE + d."""

DOMAIN_RANGE = range(1, 101)
"""Domain IDs handed out; 0 (the default domain of a user's shell) is never used."""

FASTDDS_PROFILE = Path(__file__).with_name("fastdds_profile.xml")


@dataclass
class DomainLease:
    """A held ROS_DOMAIN_ID.

    Parameters
    ----------
    domain_id : int
        The reserved domain.
    """

    domain_id: int
    _socket: socket.socket

    def env(self, base: dict[str, str] | None = None) -> dict[str, str]:
        """Environment for processes of this run: the domain, loopback discovery, Fast DDS."""
        env = dict(os.environ if base is None else base)
        env.update(
            ROS_DOMAIN_ID=str(self.domain_id),
            ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
            RMW_IMPLEMENTATION="rmw_fastrtps_cpp",
            FASTRTPS_DEFAULT_PROFILES_FILE=str(FASTDDS_PROFILE),
            PYTHONUNBUFFERED="1",
            # Each node is one process of a small loop: BLAS thread pools only add wake-up latency.
            OPENBLAS_NUM_THREADS="1",
            OMP_NUM_THREADS="1",
        )
        return env

    def release(self) -> None:
        """Give the domain back."""
        self._socket.close()


def _try_hold(domain_id: int) -> socket.socket | None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        sock.bind(("127.0.0.1", PORT_BASE + domain_id))
        sock.listen(1)
    except OSError:
        sock.close()
        return None
    return sock


def acquire_domain_id() -> DomainLease:
    """Reserve a free domain ID from ``DOMAIN_RANGE``.

    Raises
    ------
    RuntimeError
        If every domain in ``DOMAIN_RANGE`` is held by another run.
    """
    ids = list(DOMAIN_RANGE)
    # A random start spreads concurrent runs so they rarely race for the same port.
    start = random.randrange(len(ids))
    for domain_id in ids[start:] + ids[:start]:
        sock = _try_hold(domain_id)
        if sock is not None:
            return DomainLease(domain_id, sock)
    raise RuntimeError(f"no free ROS_DOMAIN_ID in {DOMAIN_RANGE.start}..{DOMAIN_RANGE.stop - 1}")


@contextmanager
def reserve_domain_id() -> Iterator[DomainLease]:
    """Context manager around :func:`acquire_domain_id` that releases the domain on exit."""
    lease = acquire_domain_id()
    try:
        yield lease
    finally:
        lease.release()


def apply_to_current_process(lease: DomainLease) -> None:
    """Point this process's own rclpy at the leased domain (call before ``rclpy.init``)."""
    keys = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION", "FASTRTPS_DEFAULT_PROFILES_FILE")
    env = lease.env()
    os.environ.update({k: env[k] for k in keys})
