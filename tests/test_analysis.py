"""Statistics and the loader of zoo logs (evaluations.npz written exactly as SB3's EvalCallback writes them)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sb3_edsac.harness.analysis import (
    TIDY_COLUMNS,
    bootstrap_ci,
    final_returns,
    final_table,
    iqm,
    learning_curves,
    load_fixed_seed_study,
    load_runs,
    load_study,
    mean_ci,
    t_quantile,
    to_markdown,
)
from sb3_edsac.harness.analysis.plot import main as plot_main
from sb3_edsac.harness.analysis.plot import plot_comparison
from sb3_edsac.harness.zoo.run_record import write_run_record


@pytest.mark.parametrize(
    ("df", "expected"), [(1, 12.7062), (2, 4.3027), (3, 3.1824), (4, 2.7764), (9, 2.2622), (30, 2.0423), (120, 1.9799)]
)
def test_t_quantile_matches_tables(df: int, expected: float) -> None:
    assert t_quantile(0.975, df) == pytest.approx(expected, abs=1e-4)
    assert t_quantile(0.025, df) == pytest.approx(-expected, abs=1e-4)


def test_mean_ci_iqm_bootstrap() -> None:
    mean, low, high = mean_ci([1.0, 2.0, 3.0, 4.0, 5.0])
    half = 2.7764 * math.sqrt(2.5) / math.sqrt(5)
    assert (mean, low, high) == pytest.approx((3.0, 3.0 - half, 3.0 + half), abs=1e-3)
    assert mean_ci([2.0]) == (2.0, 2.0, 2.0)
    assert iqm([1, 2, 3, 4, 5, 6, 7, 100]) == 4.5  # 2 trimmed from each end
    est, lo, hi = bootstrap_ci([1.0, 2.0, 3.0, 4.0, 100.0], "iqm", n_boot=500, seed=1)
    assert est == pytest.approx(3.0) and lo <= est <= hi and hi < 100.0
    assert bootstrap_ci([1.0, 2.0, 3.0], n_boot=200, seed=3) == bootstrap_ci([1.0, 2.0, 3.0], n_boot=200, seed=3)
    with pytest.raises(ValueError, match="statistic"):
        bootstrap_ci([1.0], "median")


def write_run(
    root: Path,
    algo: str,
    env: str,
    n: int,
    seed: int,
    returns: list[float],
    status: str | None = "done",
    steps: list[int] | None = None,
) -> Path:
    """A zoo run folder with ``evaluations.npz`` (2 episodes per evaluation: return - 1 and return + 1, length 50).

    :param root: the ``-f`` folder
    :param algo: algorithm key (the folder under ``root``)
    :param env: env id
    :param n: run number of the folder name
    :param seed: seed
    :param returns: mean return of each evaluation
    :param status: run record status; ``None`` writes a plain zoo ``args.yml`` instead of a record
    :param steps: evaluation steps (default 100, 200, ...)
    :return: the run folder
    """
    run = root / algo / f"{env.replace('/', '-')}_{n}"
    run.mkdir(parents=True)
    steps = steps or [100 * (i + 1) for i in range(len(returns))]
    results = np.array([[r - 1.0, r + 1.0] for r in returns])
    np.savez(run / "evaluations.npz", timesteps=np.array(steps), results=results, ep_lengths=np.full(results.shape, 50))
    if status is not None:
        write_run_record(run, algo=algo, env=env, seed=seed, status=status)
    else:  # a plain rl_zoo3 run: env and seed only in args.yml (an OrderedDict dumped by PyYAML)
        (run / env.replace("/", "-")).mkdir()
        (run / env.replace("/", "-") / "args.yml").write_text(
            f"!!python/object/apply:collections.OrderedDict\n- - - env\n    - {env}\n  - - seed\n    - {seed}\n"
        )
    return run


def test_load_curves_and_tables(tmp_path: Path) -> None:
    env = "edsac/Highway-v0"
    write_run(tmp_path, "edsac", env, 1, 0, [10.0, 20.0, 30.0])
    write_run(tmp_path, "edsac", env, 2, 1, [12.0, 22.0])  # shorter run: step 300 not reached by every seed
    write_run(tmp_path, "edsac", env, 3, 2, [0.0, 0.0], status="failed")  # left out
    write_run(tmp_path, "dsac", env, 1, 0, [1.0, 2.0], status=None)
    table = load_runs(tmp_path)
    assert list(table.columns) == TIDY_COLUMNS
    assert sorted(table.groupby("algo")["run"].nunique().items()) == [("dsac", 1), ("edsac", 2)]
    dsac = table[table["algo"] == "dsac"]
    assert dsac["seed"].tolist() == [0, 0] and dsac["env"].tolist() == [env, env]
    assert table.loc[table["algo"] == "edsac", "eval_return"].tolist() == [10.0, 20.0, 30.0, 12.0, 22.0]
    assert (table["eval_return_std"] == 1.0).all() and (table["episode_length"] == 50).all()
    assert len(load_runs(tmp_path, include_unfinished=True)) == len(table) + 2

    curves = learning_curves(table)
    e = curves[curves["algo"] == "edsac"]
    assert e["step"].tolist() == [100, 200] and e["n"].tolist() == [2, 2]
    assert e["mean"].tolist() == [11.0, 21.0]
    assert e["ci_low"].iloc[0] == pytest.approx(11.0 - 12.7062 * math.sqrt(2.0) / math.sqrt(2), abs=1e-3)

    finals = final_returns(table, last_k=1)
    assert finals.set_index(["algo", "seed"])["final_return"].to_dict() == {
        ("dsac", 0): 2.0,
        ("edsac", 0): 30.0,
        ("edsac", 1): 22.0,
    }
    assert final_returns(table, last_k=2).set_index(["algo", "seed"])["final_return"][("edsac", 0)] == 25.0
    stats = final_table(finals, n_boot=200)
    row = stats[stats["algo"] == "edsac"].iloc[0]
    assert (row["n"], row["mean"], row["std"]) == (2, 26.0, pytest.approx(math.sqrt(32.0)))
    md = to_markdown(stats)
    assert "| edsac/Highway-v0 | E-DSAC (M in [1, N]) | 2 | 26.00 +- 5.66 |" in md and "| DSAC | 1 |" in md


def test_plot_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    env = "edsac/Highway-v0"
    for i, algo in enumerate(["edsac", "edsac_m6", "dsac"]):
        for seed in range(3):
            write_run(tmp_path / "logs", algo, env, seed + 1, seed, [i + seed, 2.0 * i + seed, 3.0 * i])
    out = tmp_path / "fig"
    assert plot_main(["-f", str(tmp_path / "logs"), "-o", str(out), "--comparison", "paper", "--format", "png"]) == 0
    assert (out / "curves_paper_edsac-Highway-v0.png").stat().st_size > 1000
    assert len(pd.read_csv(out / "results.csv")) == 27 and "E-DSAC (M = 6)" in (out / "final_returns.md").read_text()
    assert plot_main(["-f", str(tmp_path / "empty"), "-o", str(out)]) == 1
    assert "no evaluations.npz" in capsys.readouterr().out


def _fixed_seed_study(root: Path, algo: str, seed_returns: dict[int, list[list[float]]], every: int = 5000) -> Path:
    """A learning-benchmark folder as ``benchmarks/learning.py run`` writes it (config.json + evaluations.jsonl)."""
    for seed, evals in seed_returns.items():
        d = root / f"seed_{seed}"
        d.mkdir(parents=True)
        (d / "config.json").write_text(json.dumps({"algo": algo, "seed": seed}))
        lines = [json.dumps({"steps": every * (i + 1), "returns": r, "lengths": [500] * len(r)}) for i, r in enumerate(evals)]
        (d / "evaluations.jsonl").write_text("\n".join(lines) + "\n")
    return root


def test_fixed_seed_study_loads_into_the_tidy_table(tmp_path: Path) -> None:
    study = _fixed_seed_study(tmp_path / "e", "edsac", {0: [[1.0, 3.0], [10.0, 20.0]], 2: [[5.0, 5.0], [7.0, 9.0]]})
    table = load_fixed_seed_study(study, tag="n5")
    assert list(table.columns) == TIDY_COLUMNS
    assert table["seed"].tolist() == [0, 0, 2, 2] and table["step"].tolist() == [5000, 10000, 5000, 10000]
    np.testing.assert_allclose(table["eval_return"], [2.0, 15.0, 5.0, 8.0])
    np.testing.assert_allclose(table["eval_return_std"], [1.0, 5.0, 0.0, 1.0])
    assert set(table["tag"]) == {"n5"} and set(table["algo"]) == {"edsac"}
    with pytest.raises(FileNotFoundError, match=r"evaluations\.jsonl"):
        load_fixed_seed_study(tmp_path / "missing")


def test_plot_command_reads_fixed_seed_studies_at_one_budget(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    e = _fixed_seed_study(tmp_path / "e", "edsac", {0: [[10.0], [20.0], [999.0]], 1: [[30.0], [40.0]]})
    d = _fixed_seed_study(tmp_path / "d", "dsac", {0: [[1.0], [3.0]], 1: [[5.0], [7.0]]})
    out = tmp_path / "fig"
    rc = plot_main(["-f", "--fixed-seed", str(e), str(d), "-o", str(out), "--format", "png", "--max-step", "10000"])
    assert rc == 0
    md = (out / "final_returns.md").read_text()
    # the 15000-step evaluation of seed 0 (999) is past the budget: finals are 20 and 40, mean 30; DSAC 3 and 7
    assert "| edsac/Highway-v0 | E-DSAC (M in [1, N]) | 2 | 30.00 +- 14.14 |" in md
    assert "| edsac/Highway-v0 | DSAC | 2 | 5.00 +- 2.83 |" in md
    assert (out / "curves_paper_edsac-Highway-v0.png").stat().st_size > 1000


def test_study_file_gives_each_comparison_at_its_budget(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _fixed_seed_study(tmp_path / "runs" / "e", "edsac", {0: [[10.0], [20.0], [30.0]]})
    _fixed_seed_study(tmp_path / "runs" / "s", "esac", {0: [[1.0], [2.0], [3.0]]})
    _fixed_seed_study(tmp_path / "runs" / "d", "dsac", {0: [[4.0], [5.0], [6.0]]})
    spec = {
        "comparisons": {
            "paper": {"max_step": 15000, "studies": {"edsac": "../runs/e", "dsac": "../runs/d"}},
            "extension": {"max_step": 5000, "studies": {"edsac": "../runs/e", "esac": "../runs/s"}},
        }
    }
    study = tmp_path / "study" / "runs.json"
    study.parent.mkdir()
    study.write_text(json.dumps(spec))
    tables = load_study(study)
    assert sorted(tables) == ["extension", "paper"]
    assert tables["paper"]["step"].max() == 15000 and set(tables["paper"]["algo"]) == {"edsac", "dsac"}
    assert tables["extension"]["step"].tolist() == [5000, 5000] and set(tables["extension"]["algo"]) == {"edsac", "esac"}
    out = tmp_path / "fig"
    assert plot_main(["--study", str(study), "-o", str(out), "--format", "png"]) == 0
    assert "| E-DSAC (M in [1, N]) | 1 | 10.00 +- n/a |" in (out / "extension" / "final_returns.md").read_text()
    assert "| E-DSAC (M in [1, N]) | 1 | 30.00 +- n/a |" in (out / "paper" / "final_returns.md").read_text()
    spec["comparisons"]["paper"]["studies"]["esac"] = "../runs/d"  # a folder holding another algorithm's runs
    study.write_text(json.dumps(spec))
    with pytest.raises(ValueError, match=r"paper\.studies\.esac"):
        load_study(study)


def test_plot_comparison_ylim_limits_the_return_axis(tmp_path: Path) -> None:
    table = load_fixed_seed_study(_fixed_seed_study(tmp_path / "e", "edsac", {0: [[-1e6], [10.0]], 1: [[-2e6], [30.0]]}))
    fig = plot_comparison(learning_curves(table), "edsac/Highway-v0", ["edsac"], "t", ylim=(-50.0, 100.0))
    assert fig.axes[0].get_ylim() == (-50.0, 100.0)
    auto = plot_comparison(learning_curves(table), "edsac/Highway-v0", ["edsac"], "t")
    assert auto.axes[0].get_ylim()[0] < -1e6


def test_study_comparison_of_its_own_draws_every_algorithm_it_holds(tmp_path: Path) -> None:
    _fixed_seed_study(tmp_path / "runs" / "e", "edsac", {0: [[10.0], [20.0]]})
    _fixed_seed_study(tmp_path / "runs" / "d", "dsac", {0: [[4.0], [5.0]]})
    spec = {"comparisons": {"n5": {"max_step": 10000, "studies": {"edsac": "runs/e", "dsac": "runs/d"}}}}
    study = tmp_path / "runs.json"
    study.write_text(json.dumps(spec))
    out = tmp_path / "fig"
    assert plot_main(["--study", str(study), "-o", str(out), "--format", "png"]) == 0
    assert (out / "n5" / "curves_all_edsac-Highway-v0.png").stat().st_size > 1000
    md = (out / "n5" / "final_returns.md").read_text()
    assert "| E-DSAC (M in [1, N]) | 1 | 20.00 +- n/a |" in md and "| DSAC | 1 | 5.00 +- n/a |" in md
