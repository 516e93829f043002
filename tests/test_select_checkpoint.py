"""``benchmarks/select_checkpoint.py``: a run's checkpoints in step order, the pick rule, and held-out protocol seeds.

The listing is checked on a run folder of named files (numeric order, the ``--from-steps`` cut, ``best_model.zip``
left out, the final model at the run's step count); the pick on hand-built scores; the scoring on real protocol
episodes of the IDM + MOBIL driver (the selection seeds are ``--seed``, ``--seed`` + 1, ...); the command line on the
bundled E-DSAC model saved as two checkpoints.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest
from helpers import benchmark_script

BUNDLED = Path(__file__).resolve().parents[1] / "models" / "edsac_highway" / "model.zip"


def _script() -> Any:
    return benchmark_script("select_checkpoint")


def _run_folder(tmp_path: Path, steps: list[int], num_timesteps: int | None) -> Path:
    run = tmp_path / "edsac-Highway-v0_1"
    (run / "edsac-Highway-v0").mkdir(parents=True)
    for k in steps:
        (run / f"rl_model_{k}_steps.zip").write_bytes(b"")
    (run / "edsac-Highway-v0.zip").write_bytes(b"")
    (run / "best_model.zip").write_bytes(b"")
    if num_timesteps is not None:
        (run / "sb3_edsac_run.json").write_text(json.dumps({"num_timesteps": num_timesteps}))
    return run


def test_checkpoints_come_in_env_step_order_from_the_cut_with_the_final_model_last(tmp_path):
    """A text sort would put 100000 before 20000 and 50000; best_model.zip (the zoo's pick) is never a candidate."""
    select = _script()
    run = _run_folder(tmp_path, [20000, 100000, 50000, 60000], num_timesteps=120000)
    found = select.checkpoints(run, from_steps=50000)
    assert [k for k, _ in found] == [50000, 60000, 100000, 120000]
    assert found[-1][1].name == "edsac-Highway-v0.zip"
    assert all(p.name != "best_model.zip" for _, p in found)


def test_the_final_model_stands_for_the_checkpoint_of_its_own_step_count(tmp_path):
    """At 100k the final model (one gradient step after the 100k checkpoint) is the one the protocol rows measure."""
    select = _script()
    run = _run_folder(tmp_path, [50000, 100000], num_timesteps=100000)
    found = select.checkpoints(run)
    assert [(k, p.name) for k, p in found] == [(50000, "rl_model_50000_steps.zip"), (100000, "edsac-Highway-v0.zip")]
    bare = _run_folder(tmp_path / "bare", [], num_timesteps=None)
    assert [k for k, _ in select.checkpoints(bare, from_steps=7)] == [7]
    with pytest.raises(ValueError, match="no checkpoint at or after 200000"):
        select.checkpoints(_run_folder(tmp_path / "early", [50000], num_timesteps=100000), from_steps=200000)


def test_pick_prefers_fewer_failures_then_the_larger_return_then_the_later_checkpoint():
    select = _script()

    def s(steps: int, failures: int, mean_return: float) -> Any:
        return select.Score("run", steps, f"m{steps}.zip", failures, 30, mean_return, 100.0)

    safe_slow, unsafe_fast = s(50000, 1, 20000.0), s(60000, 4, 35000.0)
    assert select.pick([unsafe_fast, safe_slow]) is safe_slow  # a return-first rule (the zoo's) picks the other
    assert select.pick([s(50000, 1, 18000.0), s(60000, 1, 21000.0)]).steps == 60000  # tie on failures: more return
    assert select.pick([s(70000, 1, 21000.0), s(50000, 1, 21000.0)]).steps == 70000  # full tie: the later one
    with pytest.raises(ValueError, match="no scores"):
        select.pick([])


def test_score_runs_the_protocol_on_the_held_out_seeds():
    """Two episodes from seed 5000 average the single episodes of seeds 5000 and 5001 (not seeds 0 and 1)."""
    select = _script()
    both = select.score(Path("run"), 0, Path("idm"), episodes=2, seed=5000)
    first = select.score(Path("run"), 0, Path("idm"), episodes=1, seed=5000)
    second = select.score(Path("run"), 0, Path("idm"), episodes=1, seed=5001)
    assert both.episodes == 2 and both.failures == first.failures + second.failures
    assert both.mean_return == pytest.approx((first.mean_return + second.mean_return) / 2)
    assert first.mean_return != pytest.approx(second.mean_return)  # the seeds do differ


def test_the_command_line_writes_the_scores_and_the_pick(tmp_path):
    """Two copies of the bundled model tie on everything, so the later checkpoint is the pick."""
    select = _script()
    run = tmp_path / "edsac-Highway-v0_1"
    run.mkdir()
    for k in (10000, 20000):
        shutil.copy(BUNDLED, run / f"rl_model_{k}_steps.zip")
    out, js = tmp_path / "sel.md", tmp_path / "sel.json"
    select.main(["--run", str(run), "--episodes", "1", "--out", str(out), "--json", str(js)])
    record = json.loads(js.read_text())
    assert record["seed"] == select.HELD_OUT_SEED and record["episodes"] == 1
    assert [s["steps"] for s in record["scores"]] == [10000, 20000]
    assert record["scores"][0]["mean_return"] == pytest.approx(record["scores"][1]["mean_return"])
    assert record["picks"] == {str(run): str(run / "rl_model_20000_steps.zip")}
    rows = out.read_text().splitlines()[2:]
    assert rows[0].endswith("|  |") and rows[1].endswith("| * |")
    with pytest.raises(SystemExit, match="--episodes 0"):
        select.main(["--run", str(run), "--episodes", "0"])
