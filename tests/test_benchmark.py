"""scripts/benchmark.py: its statistics, and the quick run's files, figures and one physics property."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "benchmark.py"


def _benchmark() -> ModuleType:
    spec = importlib.util.spec_from_file_location("benchmark", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_wilson_interval_matches_the_closed_form() -> None:
    """Wilson 95 % bounds against hand-computed values (z = 1.959964)."""
    wilson = _benchmark().wilson
    assert wilson(0, 10) == pytest.approx((0.0, 0.277533), abs=1e-6)
    assert wilson(5, 10) == pytest.approx((0.236593, 0.763407), abs=1e-6)
    assert wilson(10, 10) == pytest.approx((0.722467, 1.0), abs=1e-6)


def test_mean_interval_is_the_t_interval() -> None:
    """Mean ± t(0.975, n − 1) s / √n; no interval from one value; non-finite values left out."""
    mean_ci = _benchmark().mean_ci
    m, lo, hi = mean_ci([1.0, 2.0, 3.0, float("nan")])
    assert m == 2.0 and (lo, hi) == pytest.approx((2.0 - 2.484138, 2.0 + 2.484138), abs=1e-6)
    assert mean_ci([4.0]) == (4.0, None, None)


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:  # type: ignore[type-arg]
    """One ``--quick`` run (needs stable-baselines3 for the residual)."""
    pytest.importorskip("stable_baselines3")
    out = tmp_path_factory.mktemp("benchmark")
    doc = ROOT / "docs" / "benchmarks.md"
    before = doc.read_text() if doc.exists() else None
    run = subprocess.run(
        [sys.executable, str(SCRIPT), "--quick", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    assert (doc.read_text() if doc.exists() else None) == before, "--quick must not touch docs/benchmarks.md"
    return out, json.loads((out / "controllers.json").read_text())


def test_quick_files_and_schema(quick: tuple[Path, dict]) -> None:  # type: ignore[type-arg]
    """The quick set has every controller on the walk, nominal and pushed, and consistent figures."""
    out, result = quick
    assert (out / "controllers.md").is_file() and (out / "falls_vs_push.png").stat().st_size > 0
    rows = result["rows"]
    assert {r["controller"] for r in rows} == {"input", "open_loop", "compensator", "residual"}
    assert {"nominal"} < {r["scenario"] for r in rows if r["motion"] == "walk"}
    for r in rows:
        assert 0 <= r["falls"] <= r["episodes"] and r["episodes"] == len(r["seeds"])
        lo, hi = r["fall_rate_ci"]
        assert 0.0 <= lo <= r["fall_rate"] <= hi <= 1.0
        for key in ("zmp_rms_mm", "support_margin_min_mm", "distance_m"):
            if r[f"{key}_ci"] is not None:
                lo, hi = r[f"{key}_ci"]
                assert lo <= r[key] <= hi
        assert r["zmp_rms_mm"] is None or r["zmp_rms_mm"] >= 0
    assert result["settings"]["quick"] is True


def test_quick_input_falls_at_least_as_often_as_compensator(quick: tuple[Path, dict]) -> None:  # type: ignore[type-arg]
    """Physics: the statically stable input played at speed is no better than the equilibrated,
    compensated motion on the nominal walk (here it falls and the compensated walk does not)."""
    _, result = quick
    rows = {(r["controller"], r["scenario"]): r for r in result["rows"] if r["motion"] == "walk"}
    assert rows[("input", "nominal")]["falls"] >= rows[("compensator", "nominal")]["falls"]
    assert rows[("input", "nominal")]["fall_rate"] == 1.0 and rows[("compensator", "nominal")]["falls"] == 0
    # The compensated walk also ends where the plan does; the fallen input walk does not get there.
    assert rows[("compensator", "nominal")]["distance_m"] > 0.8
    assert rows[("input", "nominal")]["distance_m"] < 0.5
