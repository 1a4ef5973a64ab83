"""Regenerate ``msgdefs.json``: the ROS 2 Jazzy definitions of the package's own message types.

``{type: definition}`` in rosbag2's MCAP schema format (the type's fields, then each dependency after a
line of 80 '=' and ``MSG: pkg/Type``), from the Jazzy type store shipped by ``rosbags``.  The package
builds its type store from these (``cdr.typestore``: 0.11 s instead of 0.28 s for the whole Jazzy store);
``test/test_cdr.py`` checks they still equal rosbags' Jazzy store.

Run:  .venv/bin/python wt_drivetrain/data/make_msgdefs.py
"""
from __future__ import annotations

import json
from pathlib import Path

from wt_drivetrain.cdr import OWN_TYPES, jazzy_store


def definitions() -> dict[str, str]:
    ts = jazzy_store()
    return {t: ts.generate_msgdef(t, ros_version=2)[0] for t in OWN_TYPES}


if __name__ == "__main__":
    out = Path(__file__).with_name("msgdefs.json")
    out.write_text(json.dumps(definitions(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {out}")
