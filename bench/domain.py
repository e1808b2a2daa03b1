"""A ROS_DOMAIN_ID for one benchmark run that no test run or other benchmark on this machine holds
(railgrip_ros.domain_lock: the same locks as tests/conftest.py), so a benchmark never shares a domain with
anyone's test run (seen once: a soak probe that stopped hearing its sim)."""

from __future__ import annotations

import os

from railgrip_ros.domain_lock import isolated_ros_env, lock_free_domain

_held = []  # the open lock files: the locks last as long as the process


def ros_env(offset: int = 0) -> dict[str, str]:
    """os.environ with a free ROS_DOMAIN_ID (1..100, tried from the pid on) and localhost discovery; the
    domain is also put into os.environ so rclpy in this process joins it."""
    domain, lock = lock_free_domain(os.getpid() + offset)
    _held.append(lock)
    os.environ.update(isolated_ros_env(domain))
    env = dict(os.environ)
    env.pop("ROS_STATIC_PEERS", None)
    return env
