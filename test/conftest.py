"""Shared test fixtures.

Every ROS process a test starts must stay on loopback and on a DDS domain of its own, so parallel
runs (and other users on the subnet) never cross-talk: use ``ros_env``.
"""
from __future__ import annotations

import itertools
import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAPER_YAML = REPO / "config" / "paper.yaml"
_domains = itertools.count((os.getpid() * 7) % 60 + 20)


def next_domain_id() -> int:
    """A DDS domain for one test: 20..101 (valid for Linux's default port mapping)."""
    return 20 + (next(_domains) - 20) % 82


@pytest.fixture
def ros_env() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(next_domain_id())
    env.setdefault("AMENT_PREFIX_PATH", f"{REPO / 'install'}:{Path(sys.prefix)}")
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture
def paper_yaml() -> Path:
    return PAPER_YAML
