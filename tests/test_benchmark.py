"""scripts/benchmark.py as a program: the quick run's files and figures (its rows are h5gym.eval's
summaries of its episodes), a subset of the controllers, and one physics property."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from h5gym.eval import DEFAULT_SETUPS, NOMINAL, push_scenario, summarise

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "benchmark.py"


def _run(out: Path, *args: str) -> dict:  # type: ignore[type-arg]
    """Run the script with ``args`` into ``out``; its controllers.json."""
    run = subprocess.run(
        [sys.executable, str(SCRIPT), "--out", str(out), *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads((out / "controllers.json").read_text())  # type: ignore[no-any-return]


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:  # type: ignore[type-arg]
    """One ``--quick`` run on one seed (needs stable-baselines3 for the residual)."""
    pytest.importorskip("stable_baselines3")
    out = tmp_path_factory.mktemp("benchmark")
    doc = ROOT / "docs" / "benchmarks.md"
    before = doc.read_text() if doc.exists() else None
    result = _run(out, "--quick", "--episodes", "1")
    assert (doc.read_text() if doc.exists() else None) == before, "--quick must not touch docs/benchmarks.md"
    return out, result


def test_quick_files_and_schema(quick: tuple[Path, dict]) -> None:  # type: ignore[type-arg]
    """The quick set has every controller on the walk, nominal and pushed, and consistent figures."""
    out, result = quick
    assert (out / "controllers.md").is_file() and (out / "falls_vs_push.png").stat().st_size > 0
    rows = result["rows"]
    assert [r["controller"] for r in rows[:4]] == list(DEFAULT_SETUPS)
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


def test_quick_rows_are_the_summaries_of_its_episodes(quick: tuple[Path, dict]) -> None:  # type: ignore[type-arg]
    """Each row is h5gym.eval.summarise of the row's episodes as the run logged them."""
    out, result = quick
    logged = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    by_scenario = {s.name: s for s in (NOMINAL, push_scenario("sagittal", 10.0))}
    for row in result["rows"]:
        scenario = by_scenario[row["scenario"]]
        keys = [
            json.dumps(
                ["run_episode", row["controller"], row["motion"], scenario.kwargs, seed], sort_keys=True
            )
            for seed in row["seeds"]
        ]
        episodes = [next(e["result"] for e in logged if e["key"] == key) for key in keys]
        assert summarise(row["controller"], row["motion"], scenario, row["seeds"], episodes) == row


def test_controllers_subset_needs_no_policy(tmp_path: Path) -> None:
    """``--controllers input`` plays only that setup, and without the residual no policy is read."""
    result = _run(
        tmp_path,
        "--quick",
        "--controllers",
        "input",
        "--episodes",
        "1",
        "--jobs",
        "1",
        "--policy",
        str(tmp_path / "none"),
    )
    assert [(r["controller"], r["scenario"]) for r in result["rows"]] == [
        ("input", "nominal"),
        ("input", "push_sagittal_10Ns"),
    ]
    assert result["settings"]["controllers"] == ["input"]
    assert result["rows"][0]["falls"] == 1
