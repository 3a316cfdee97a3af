"""Short motion files for the environment tests (dicts of a motion file's YAML)."""

from __future__ import annotations

from typing import Any

#: A one-step walk (3 s, standing still for the first 0.6 s) for the API tests.
SHORT_WALK: dict[str, Any] = {"plugin": "walk", "params": {"steps": 1, "step_time": 0.8, "settle_time": 0.6}}
#: The same with a long, lowered step: both landings are clean touchdowns (an early-touchdown box fits).
LONG_STEP: dict[str, Any] = {
    **SHORT_WALK,
    "params": {**SHORT_WALK["params"], "step_length": 0.26, "torso_height": 0.66},
}
