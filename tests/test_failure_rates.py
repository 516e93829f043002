"""``benchmarks/failure_rates.py``: failures per 100 s driven from a run's Monitor file, its fixed-seed evaluations and
a protocol folder, counted over the right window and the env steps driven, with exact Poisson intervals.

The run folders are written as the real writers write them: SB3's Monitor file format, the evaluation records'
JSON lines, the run record, the protocol's CSV writer.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from helpers import benchmark_script

from sb3_edsac.harness.evaluation.fixed_seed import EVALUATIONS_FILE
from sb3_edsac.harness.evaluation.report import EPISODES_CSV, write_csv
from sb3_edsac.harness.zoo.run_record import write_run_record


def _script() -> Any:
    return benchmark_script("failure_rates")


def _run(folder: Path, lengths: list[int], resumed_from: str | None = None, evaluations: list[dict] | None = None) -> Path:
    """A run folder: the Monitor file of training episodes of these lengths (env steps), a run record, evaluations."""
    run = folder / "study" / "edsac" / "edsac-Highway-v0_1"
    run.mkdir(parents=True)
    rows = "".join(f"{float(n)},{n},0.0\n" for n in lengths)
    (run / "0.monitor.csv").write_text('#{"t_start": 0.0, "env_id": "edsac/Highway-v0"}\nr,l,t\n' + rows)
    write_run_record(run, seed=3, resumed_from=resumed_from)
    (run / EVALUATIONS_FILE).write_text("".join(json.dumps(r) + "\n" for r in evaluations or []))
    return run


def _episode(policy: str, failure: str, steps: int) -> dict[str, Any]:
    return {"policy": policy, "episode": 0, "failure": failure, "steps": steps}


def test_training_rate_counts_the_episodes_that_start_in_the_window_by_steps_driven(tmp_path: Path) -> None:
    fr = _script()
    # starts 0, 500, 700, 1200, 1500: the window [500, 1500) holds the episodes of 200, 500 and 300 steps
    run = _run(tmp_path, [500, 200, 500, 300, 500])
    rate = fr.training_rate(run, 500, 1500)
    assert (rate.episodes, rate.failures) == (3, 2)  # a full-length episode is no failure
    assert rate.steps == 1000
    assert rate.per_100s == pytest.approx(2 / (1000 * fr.STEP_S) * 100.0)  # by steps driven, not per episode


def test_a_resumed_run_counts_its_episodes_from_the_checkpoint_it_resumed(tmp_path: Path) -> None:
    fr = _script()
    run = _run(tmp_path, [100, 500, 500], resumed_from="old/rl_model_1000_steps.zip")  # starts 1000, 1100, 1600
    assert fr.resumed_at(run) == 1000
    rate = fr.training_rate(run, 1000, 1100)
    assert (rate.episodes, rate.failures) == (1, 1)
    assert fr.training_rate(run, 0, 1000).episodes == 0  # before the checkpoint this run drove nothing


def test_a_run_resumed_from_something_else_than_a_checkpoint_is_an_error_naming_it(tmp_path: Path) -> None:
    fr = _script()
    run = _run(tmp_path, [500], resumed_from="old/edsac-Highway-v0.zip")
    with pytest.raises(ValueError, match=r"edsac-Highway-v0\.zip"):
        fr.resumed_at(run)


def test_evaluation_rate_reads_the_records_after_the_window_start_up_to_its_end(tmp_path: Path) -> None:
    fr = _script()
    records = [
        {"steps": 5000, "failures": ["collision", None], "lengths": [100, 500]},  # the window's start: not counted
        {"steps": 10000, "failures": [None, "off_road"], "lengths": [500, 250]},
        {"steps": 15000, "failures": ["collision", "collision"], "lengths": [10, 10]},  # after the end
    ]
    rate = fr.evaluation_rate(_run(tmp_path, [500], evaluations=records), 5000, 10000)
    assert (rate.episodes, rate.failures) == (2, 1)
    assert rate.steps == 750


def test_protocol_rate_counts_failed_episodes_of_the_named_policy(tmp_path: Path) -> None:
    fr = _script()
    write_csv(
        tmp_path / EPISODES_CSV,
        [_episode("a", "none", 1000), _episode("a", "collision", 200), _episode("b", "off_road", 50)],
    )
    rate = fr.protocol_rate(tmp_path, "a")
    assert (rate.episodes, rate.failures, rate.steps) == (2, 1, 1200)
    assert rate.per_100s == pytest.approx(100.0 / (1200 * fr.STEP_S))
    with pytest.raises(ValueError, match="several policies"):
        fr.protocol_rate(tmp_path)
    with pytest.raises(ValueError, match="'c'"):
        fr.protocol_rate(tmp_path, "c")


def _poisson_tail_at_most(k: int, mean: float) -> float:  # an independent sum: factorials, no logs
    return sum(math.exp(-mean) * mean**i / math.factorial(i) for i in range(k + 1))


@pytest.mark.parametrize("count", [1, 3, 17])
def test_the_poisson_interval_puts_a_quarter_tail_on_each_side(count: int) -> None:
    low, high = _script().poisson_interval(count)
    assert low < count < high
    assert _poisson_tail_at_most(count, high) == pytest.approx(0.025, rel=1e-6)  # P(X <= k; high)
    assert 1.0 - _poisson_tail_at_most(count - 1, low) == pytest.approx(0.025, rel=1e-6)  # P(X >= k; low)


def test_no_failure_has_a_zero_lower_bound_and_the_closed_form_upper_one() -> None:
    low, high = _script().poisson_interval(0)
    assert low == 0.0
    assert high == pytest.approx(-math.log(0.025))  # P(X = 0; high) = exp(-high) = 0.025


def test_the_table_puts_the_three_rates_of_a_run_side_by_side(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fr = _script()
    run = _run(tmp_path, [500, 200], evaluations=[{"steps": 1000, "failures": [None], "lengths": [500]}])
    protocol = tmp_path / "protocol"
    protocol.mkdir()
    write_csv(protocol / EPISODES_CSV, [_episode("p", "collision", 500), _episode("p", "none", 1000)])
    fr.main(["--window", "0", "1000", f"{run}={protocol}"])
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("| study/"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "3"  # the seed from the run record
    rate = {steps: f"{100.0 / (steps * fr.STEP_S):.3f}" for steps in (700, 1500)}  # one failure in that many steps
    assert cells[2].startswith(f"1 / 2 (700 steps): {rate[700]}")  # training: the 200-step episode failed
    assert cells[3].startswith("0 / 1 (500 steps): 0.000")
    assert cells[4].startswith(f"1 / 2 (1,500 steps): {rate[1500]}")
    assert cells[5] == f"{1.0 - math.exp(-100.0 / (700 * fr.STEP_S)):.0%}"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--window", "10", "10"], "START < END"),
        (["--window", "0", "10"], "no Monitor file"),
        (["--window", "5000", "6000"], "no training episode"),
    ],
)
def test_bad_input_is_a_usage_error_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    fr = _script()
    run = _run(tmp_path, [500]) if message != "no Monitor file" else tmp_path
    with pytest.raises(SystemExit):
        fr.main([*args, str(run)])
    assert message in capsys.readouterr().err
