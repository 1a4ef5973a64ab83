"""Shared test fixtures.

Every ROS process a test starts must stay on loopback and on a DDS domain of its own, so parallel
runs (and other users on the subnet) never cross-talk: use ``ros_env``.
"""
from __future__ import annotations

import atexit
import itertools
import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAPER_YAML = REPO / "config" / "paper.yaml"
_domains = itertools.count((os.getpid() * 7) % 60 + 20)
#: leases of the domains handed out last (an flock per domain, shared by every copy of the suite on
#: this machine): two suites running side by side never get the same domain at the same time
_LEASE_DIR = Path(os.environ.get("WT_TEST_DOMAIN_LOCKS", "/tmp/wt_drivetrain_test_domains"))
_leases: list = []
_KEEP_LEASES = 4


def next_domain_id() -> int:
    """A DDS domain for one test: 20..101 (valid for Linux's default port mapping), leased so that no
    other copy of this suite on the machine uses it while this test may still run (the last
    ``_KEEP_LEASES`` domains stay leased). Other ROS work on a domain is caught by the launcher's and
    the nodes' own graph checks."""
    import fcntl

    _LEASE_DIR.mkdir(parents=True, exist_ok=True)
    for _ in range(82):
        dom = 20 + (next(_domains) - 20) % 82
        if any(d == dom for d, _f in _leases):
            continue
        f = open(_LEASE_DIR / f"{dom}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _leases.append((dom, f))
        while len(_leases) > _KEEP_LEASES:
            _leases.pop(0)[1].close()
        return dom
    raise RuntimeError(f"no free ROS domain among 20..101 (leases in {_LEASE_DIR})")


def load_factor() -> float:
    """How much slower than idle a process runs now: the 1-minute load beyond the core count (a node that
    gets half a core answers in twice the time), at least 1. Tests stretch latency limits by it; the idle
    figures are benchmarks."""
    return max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))


def _release_leases() -> None:
    while _leases:
        _leases.pop(0)[1].close()


atexit.register(_release_leases)


@pytest.fixture
def ros_env() -> dict[str, str]:
    from wt_drivetrain.launcher import remove_stale_shm_ports

    # a node SIGKILLed during its DDS start-up (several tests do that) can leave a Fast DDS port file that
    # hangs the next participant drawing that port; the launcher removes them too, not every test uses it
    remove_stale_shm_ports()
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(next_domain_id())
    env.setdefault("AMENT_PREFIX_PATH", f"{REPO / 'install'}:{Path(sys.prefix)}")
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture
def paper_yaml() -> Path:
    return PAPER_YAML
