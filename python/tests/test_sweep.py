"""The Ray runner (`blimp_rl.sweep`) on a local Ray with 2 workers writes
the rows `blimp experiment` writes, and refuses what cannot work before any
task runs."""

import json
import os
import subprocess

import pytest

if os.environ.get("BLIMP_REQUIRE_RAY"):
    import ray  # CI installs Ray: a missing one fails there instead of skipping
else:
    ray = pytest.importorskip("ray", reason="Ray is not installed here (pip install ray); CI installs it")

from blimp_rl import sweep

QUICK = "[dp]\nd_step_m = 0.2\nv_step_mps = 0.05\naction_count = 17\n"


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def rows(path):
    document = json.loads(path.read_text())
    document.pop("wall_seconds")
    return document


@pytest.mark.parametrize("experiment", ["fig3", "fig6"])
def test_three_ray_tasks_write_the_rows_of_the_cli(local_ray, tmp_path, blimp_binary, experiment):
    config = tmp_path / "quick.toml"
    config.write_text(QUICK)
    cache = tmp_path / "cache"
    flags = ["--runs", "3", "--seconds", "120", "--config", str(config), "--cache", str(cache)]
    subprocess.run(
        [str(blimp_binary), "experiment", experiment, *flags, "--quiet", "--out", str(tmp_path / "cli")],
        check=True,
        capture_output=True,
    )
    done = sweep.run_sharded(
        experiment, tmp_path / "ray", shards=3, runs=3, seconds=120, config=config, cache=cache
    )
    assert [name for name, _, _ in done] == [experiment]
    for k in (1, 2, 3):
        assert (tmp_path / "ray" / "shards" / str(k) / f"{experiment}.shard.json").exists()
    cli = rows(tmp_path / "cli" / f"{experiment}.json")
    merged = rows(tmp_path / "ray" / f"{experiment}.json")
    assert merged["rows"] == cli["rows"]
    assert merged == cli
    assert (tmp_path / "ray" / f"{experiment}.csv").read_bytes() == (tmp_path / "cli" / f"{experiment}.csv").read_bytes()


def test_settings_that_cannot_work_are_refused_before_any_task(tmp_path):
    with pytest.raises(ValueError, match="names no experiment"):
        sweep.run_sharded("fig9", tmp_path, shards=2)
    with pytest.raises(ValueError, match="shards must be at least 1"):
        sweep.run_sharded("fig3", tmp_path, shards=0)
    bad = tmp_path / "bad.toml"
    bad.write_text("[flight]\ntarget_m = -3.0\n")
    with pytest.raises(ValueError, match="target_m"):
        sweep.run_sharded("fig3", tmp_path, shards=2, config=bad)
