"""``sb3-edsac select``: a run's checkpoints in step order, the pick rules, and held-out protocol seeds.

The listing is checked on a run folder of named files (numeric order, the ``--from-steps`` cut, ``best_model.zip``
left out, the final model at the run's step count); the rules on hand-built scores; the scoring on real protocol
episodes of the IDM + MOBIL driver (the selection seeds are ``--seed``, ``--seed`` + 1, ...); the command line and the
worker processes on the bundled E-DSAC model and the study's candidate saved as checkpoints.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from sb3_edsac.harness import cli
from sb3_edsac.harness.evaluation import selection as select
from sb3_edsac.harness.evaluation.protocol import EvalConfig

REPO = Path(__file__).resolve().parents[1]
BUNDLED = REPO / "models" / "edsac_highway" / "model.zip"
CANDIDATE = REPO / "studies" / "paper_reproduction" / "candidates" / "ft_lr_700k_s0" / "model.zip"
SHORT = EvalConfig(duration_s=5.0)
"""5 s selection episodes: long enough for the two policies' returns to differ."""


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
    run = _run_folder(tmp_path, [20000, 100000, 50000, 60000], num_timesteps=120000)
    found = select.checkpoints(run, from_steps=50000)
    assert [k for k, _ in found] == [50000, 60000, 100000, 120000]
    assert found[-1][1].name == "edsac-Highway-v0.zip"
    assert all(p.name != "best_model.zip" for _, p in found)


def test_the_final_model_stands_for_the_checkpoint_of_its_own_step_count(tmp_path):
    """At 100k the final model (one gradient step after the 100k checkpoint) is the one the protocol rows measure."""
    run = _run_folder(tmp_path, [50000, 100000], num_timesteps=100000)
    found = select.checkpoints(run)
    assert [(k, p.name) for k, p in found] == [(50000, "rl_model_50000_steps.zip"), (100000, "edsac-Highway-v0.zip")]
    bare = _run_folder(tmp_path / "bare", [], num_timesteps=None)
    assert [k for k, _ in select.checkpoints(bare, from_steps=7)] == [7]
    with pytest.raises(ValueError, match="no checkpoint at or after 200000"):
        select.checkpoints(_run_folder(tmp_path / "early", [50000], num_timesteps=100000), from_steps=200000)


def test_pick_prefers_fewer_failures_then_the_larger_return_then_the_later_checkpoint():

    def s(steps: int, failures: int, mean_return: float) -> Any:
        return select.Score("run", steps, f"m{steps}.zip", failures, 30, mean_return, 100.0, 95.0)

    safe_slow, unsafe_fast = s(50000, 1, 20000.0), s(60000, 4, 35000.0)
    assert select.pick([unsafe_fast, safe_slow]).score is safe_slow  # a return-first rule (the zoo's) picks the other
    assert select.pick([s(50000, 1, 18000.0), s(60000, 1, 21000.0)]).score.steps == 60000  # tie on failures: more return
    assert select.pick([s(70000, 1, 21000.0), s(50000, 1, 21000.0)]).score.steps == 70000  # full tie: the later one
    with pytest.raises(ValueError, match="no scores"):
        select.pick([])
    with pytest.raises(ValueError, match="'fastest'"):
        select.pick([safe_slow], rule="fastest")


def test_the_faster_rule_picks_the_safest_of_the_checkpoints_fast_enough_and_says_when_none_is():
    def s(steps: int, failures: int, speed: float, traffic: float = 95.0) -> Any:
        return select.Score("run", steps, f"m{steps}.zip", failures, 20, 1000.0 * steps, speed, traffic)

    slow_safe, level, fast, faster = s(60000, 0, 90.0), s(70000, 2, 95.0), s(80000, 3, 99.0), s(90000, 6, 104.0)
    runs = [slow_safe, level, fast, faster]
    assert (slow_safe.gain_kmh, faster.gain_kmh) == (-5.0, 9.0)  # ego minus traffic, not the other way round
    assert select.pick(runs).score is slow_safe
    chosen = select.pick(runs, rule="faster")  # at least level with the traffic: level counts (>=)
    assert chosen.score is level and not chosen.fallback and chosen.rule == "faster"
    assert select.pick(runs, rule="faster", min_gain_kmh=3.0).score is fast  # fewest failures of the two fast enough
    none = select.pick(runs, rule="faster", min_gain_kmh=20.0)
    assert none.score is slow_safe and none.fallback  # nothing that fast: the safest, flagged
    assert select.pick([s(60000, 0, 120.0, traffic=float("nan"))], rule="faster").fallback  # no traffic seen: not fast


def test_score_runs_the_protocol_on_the_held_out_seeds():
    """Two episodes from seed 5000 average the single episodes of seeds 5000 and 5001 (not seeds 0 and 1)."""
    both = select.score(Path("run"), 0, Path("idm"), episodes=2, seed=5000, config=SHORT)
    first = select.score(Path("run"), 0, Path("idm"), episodes=1, seed=5000, config=SHORT)
    second = select.score(Path("run"), 0, Path("idm"), episodes=1, seed=5001, config=SHORT)
    assert both.episodes == 2 and both.failures == first.failures + second.failures
    assert both.mean_return == pytest.approx((first.mean_return + second.mean_return) / 2)
    assert first.mean_return != pytest.approx(second.mean_return)  # the seeds do differ


def test_the_command_line_writes_the_scores_and_the_pick(tmp_path, capsys):
    """Two copies of the bundled model tie on everything, so the later checkpoint is the pick."""
    run = tmp_path / "edsac-Highway-v0_1"
    run.mkdir()
    for k in (10000, 20000):
        shutil.copy(BUNDLED, run / f"rl_model_{k}_steps.zip")
    out, js = tmp_path / "sel.md", tmp_path / "sel.json"
    argv = ["select", str(run), "--episodes", "1", "--duration", "5", "--out", str(out), "--json", str(js)]
    assert cli.main(argv) == 0
    record = json.loads(js.read_text())
    assert record["seed"] == select.HELD_OUT_SEED and record["episodes"] == 1 and record["rule"] == "safest"
    assert [s["steps"] for s in record["scores"]] == [10000, 20000]
    assert record["scores"][0]["mean_return"] == pytest.approx(record["scores"][1]["mean_return"])
    assert record["picks"] == {str(run): str(run / "rl_model_20000_steps.zip")}
    assert record["fallback"] == {str(run): False}
    rows = out.read_text().splitlines()[2:]
    assert rows[0].endswith("|  |") and rows[1].endswith("| * |")
    capsys.readouterr()
    for bad, named in (
        (["--episodes", "0"], "--episodes 0"),
        (["--workers", "0"], "--workers 0"),
        (["--min-gain", "2"], "--min-gain 2.0: only --rule faster"),
        (["--from-steps", "30000"], "no checkpoint at or after 30000"),
    ):
        with pytest.raises(SystemExit):
            cli.main(["select", str(run), *bad])
        assert named in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["select", str(tmp_path / "missing")])
    assert "missing: not a folder" in capsys.readouterr().err
    empty = tmp_path / "edsac-Highway-v0_2"
    empty.mkdir()
    with pytest.raises(SystemExit):
        cli.main(["select", str(run), str(empty), "--episodes", "1", "--duration", "5"])
    printed = capsys.readouterr()
    assert "edsac-Highway-v0_2: no checkpoint at or after 0" in printed.err
    assert "rl_model" not in printed.out and "| 10000 |" not in printed.out  # refused before the first run was scored


def test_worker_processes_give_the_scores_of_one_process_in_step_order(tmp_path):
    """Two different policies as two checkpoints: a pool that returned them as they finish would swap the rows."""
    run = tmp_path / "edsac-Highway-v0_1"
    run.mkdir()
    shutil.copy(CANDIDATE, run / "rl_model_10000_steps.zip")
    shutil.copy(BUNDLED, run / "rl_model_20000_steps.zip")
    one, picked_one = select.select_checkpoint(run, episodes=1, config=SHORT)
    two, picked_two = select.select_checkpoint(run, episodes=1, config=SHORT, workers=2)
    assert [s.steps for s in two] == [10000, 20000]
    assert one[0].mean_return != pytest.approx(one[1].mean_return)  # the two policies do differ
    assert [(s.mean_return, s.failures, s.speed_kmh) for s in two] == [(s.mean_return, s.failures, s.speed_kmh) for s in one]
    assert picked_two.score.path == picked_one.score.path
