"""A ROS_DOMAIN_ID that no other test run or benchmark on this machine holds (imports no rclpy).

DDS tests and benchmarks start processes that discover everything in their domain: a foreign sim or test node
in the same domain would take their commands and publish its own /diagnostics.  Each run therefore takes a
domain of its own: an exclusive flock on `railgrip_ros_domain_<id>.lock` in the temp folder, held for as long
as the returned file stays open (the lock goes with the process, so a killed run frees its domain).
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from typing import IO


def lock_free_domain(start: int | None = None) -> tuple[int, IO]:
    """(a ROS_DOMAIN_ID in 1..100, its open lock file): the first free one from `start` (default the pid) on.
    Close the file to free the domain."""
    first = os.getpid() if start is None else start
    for i in range(100):
        domain = 1 + (first + i) % 100
        f = open(os.path.join(tempfile.gettempdir(), f"railgrip_ros_domain_{domain}.lock"), "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        return domain, f
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..100")


def isolated_ros_env(domain: int) -> dict[str, str]:
    """The environment variables that put a process into `domain` with discovery on this host only."""
    return {"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
