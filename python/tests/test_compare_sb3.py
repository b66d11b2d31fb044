"""The SB3 comparison's own bookkeeping (python/benchmarks/compare_sb3.py):
runs split by method and budget merge into one table with the right
learning times, a missing budget is refused by name, and the script runs
end to end for GP Monte Carlo (SB3 itself is not installed in CI)."""

import importlib.util
import json
import subprocess
import sys

import pytest

from conftest import REPO

SCRIPT = REPO / "python" / "benchmarks" / "compare_sb3.py"


@pytest.fixture(scope="module")
def compare():
    spec = importlib.util.spec_from_file_location("compare_sb3", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def row(budget_s, ratio, wall_s, cpu_s, steps_seen=None, collisions=0):
    return dict(budget_s=budget_s, steps_seen=steps_seen or budget_s * 2, ratio=ratio,
                rms_m=0.2 * ratio, collisions=collisions, learn_wall_s=wall_s, learn_cpu_s=cpu_s)


def write_results(folder, results):
    folder.mkdir()
    (folder / "results.json").write_text(json.dumps(results))
    return folder


def test_seed_lists_read_as_spans(compare):
    assert compare.seed_list([6004, 6000, 6001, 6002, 6003, 6007]) == "6000-6004, 6007"
    assert compare.seed_list([5]) == "5"


def test_runs_split_by_budget_merge_with_each_methods_learning_time(compare, tmp_path):
    # GP Monte Carlo learns each budget from scratch (its time is the sum);
    # an SB3 agent learns on (its time is the last budget's, cumulative).
    first = write_results(tmp_path / "a", {
        "gp-mc": [dict(seed=1, rows=[row(120, 1.5, 1.0, 0.9)])],
        "sac": [dict(seed=1, rows=[row(120, 8.0, 5.0, 4.0)])],
    })
    second = write_results(tmp_path / "b", {
        "gp-mc": [dict(seed=1, rows=[row(300, 1.2, 2.0, 1.8)])],
        "sac": [dict(seed=1, rows=[row(300, 3.0, 12.0, 11.0)])],
    })
    results = compare.merged([first, second], [120, 300])
    gp, sac = results["gp-mc"][0], results["sac"][0]
    assert [r["ratio"] for r in gp["rows"]] == [1.5, 1.2]
    assert (gp["wall_s"], gp["cpu_s"]) == pytest.approx((3.0, 2.7))
    assert (sac["wall_s"], sac["cpu_s"]) == (12.0, 11.0)


def test_a_run_missing_a_budget_is_refused_by_name(compare, tmp_path):
    folder = write_results(tmp_path / "a", {"ppo": [dict(seed=7, rows=[row(120, 8.0, 1.0, 1.0)])]})
    with pytest.raises(SystemExit, match=r"ppo seed 7 has no row for budget\(s\) \[300\]"):
        compare.merged([folder], [120, 300])


def test_the_table_gives_medians_ranges_and_the_steps_a_rollout_overran(compare):
    budgets = [120, 300]
    results = {
        "gp-mc": [dict(seed=s, rows=[row(120, r, 1.0, 1.0), row(300, r - 0.1, 2.0, 2.0)],
                       wall_s=3.0, cpu_s=3.0) for s, r in [(0, 1.2), (1, 1.4), (2, 1.3)]],
        # PPO finishes its 2,048-step rollout whatever the budget.
        "ppo": [dict(seed=0, rows=[row(120, 8.8, 1.0, 1.0, steps_seen=2048, collisions=40),
                                   row(300, 8.8, 1.0, 1.0, steps_seen=2048, collisions=40)],
                     wall_s=1.0, cpu_s=1.0)],
    }
    lines = compare.table(results, budgets).splitlines()
    assert lines[2] == "| gp-mc (0-2) | 1.30 (1.20-1.40) | 1.20 (1.10-1.30) | 0 / 0 | 3 s / 3 s |"
    assert lines[3].startswith("| ppo (0) | 8.80 (8.80-8.80) | 8.80 (8.80-8.80) | 40 / 40 |")
    assert lines[4] == "| ppo: steps learned from | 2,048 | 2,048 | | |"
    assert len(lines) == 5, "GP Monte Carlo learned from its budgets' steps exactly: no steps row"


def test_the_script_runs_gp_monte_carlo_end_to_end(tmp_path):
    out = tmp_path / "compare"
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--methods", "gp-mc", "--seeds", "3", "--budgets", "20",
         "--out", str(out)],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr
    results = json.loads((out / "results.json").read_text())
    (run,) = results["gp-mc"]
    (scored,) = run["rows"]
    assert run["seed"] == 3 and scored["budget_s"] == 20 and scored["steps_seen"] == 40
    # 20 s of learning do not yet hold at PD^2-T_2's level, and the score
    # is a real ratio of two holds' RMS.
    assert 1.0 < scored["ratio"] < 20.0
    assert "| gp-mc (3) |" in (out / "table.md").read_text()
