"""Experiments on a Ray cluster: the slices of ``blimp experiment NAME
--shard K/N`` run as Ray tasks and merged into the files the CLI writes.

    python -m blimp_rl.sweep fig2 --shards 10 --runs 10 --out runs/fig2-ray
    python -m blimp_rl.sweep all --shards 20 --address auto --out runs/all

Ray schedules the tasks (one CPU each by default) on a local Ray, or on a
cluster with ``--address``. Each task runs one slice with the same library
calls as ``blimp experiment --shard K/N`` and hands its shard files back to
the driver, so the workers need no shared file system; the driver writes
them under ``OUT/shards/K`` and merges them into ``OUT`` as ``blimp
experiment merge`` does. The rows are the ones the unsharded CLI run
writes: every run depends only on the settings and its seed.

Needs ``pip install ray`` (not a dependency of the package).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import tempfile
from typing import Dict, List, Optional, Sequence, Tuple, Union

from . import _native

PathLike = Union[str, "os.PathLike[str]"]

#: The experiments, as ``blimp experiment`` names them (from the native
#: module, so that a new experiment is here without a second list).
EXPERIMENTS = tuple(_native.experiment_names())


def _slice(
    experiment: str,
    index: int,
    count: int,
    options: dict,
    config_text: Optional[str],
    learner_text: Optional[str],
) -> Dict[str, bytes]:
    """One slice, run where Ray put it: its shard files by path in the slice."""
    with tempfile.TemporaryDirectory(prefix=f"blimp-slice-{index}-") as work:
        work_path = pathlib.Path(work)
        files = {}
        for key, text in (("config", config_text), ("learner", learner_text)):
            if text is not None:
                path = work_path / f"{key}.toml"
                path.write_text(text)
                files[key] = str(path)
        out = work_path / "out"
        _native.run_experiment(
            experiment,
            str(out),
            shard=(index, count),
            config=files.get("config"),
            learner=files.get("learner"),
            **options,
        )
        return {
            str(path.relative_to(out)): path.read_bytes()
            for path in sorted(out.rglob("*.shard.json"))
        }


def run_sharded(
    experiment: str,
    out: PathLike,
    *,
    shards: int,
    runs: int = 10,
    seed: int = 0,
    seconds: Optional[float] = None,
    config: Optional[PathLike] = None,
    learner: Optional[PathLike] = None,
    fig2_refit_every: int = 2000,
    cache: PathLike = _native.DEFAULT_CACHE_DIR,
    dpi: int = 100,
    address: Optional[str] = None,
    cpus_per_task: int = 1,
) -> List[Tuple[str, str, float]]:
    """Run ``experiment`` as ``shards`` Ray tasks and merge them into ``out``.

    The keyword arguments are ``blimp experiment``'s flags; ``address`` is
    Ray's (``None``: the Ray this process already joined, or a new local
    one; ``"auto"``: the running cluster). Returns each experiment's
    ``(name, finding, wall seconds)``, the wall time summed over its slices.
    Raises ``ValueError`` for settings that cannot work, before any task runs.
    """
    import ray

    if experiment not in EXPERIMENTS:
        raise ValueError(f"`{experiment}` names no experiment: {', '.join(EXPERIMENTS)}")
    if shards < 1:
        raise ValueError(f"shards must be at least 1, not {shards}")
    if runs < 1:
        raise ValueError(f"runs must be at least 1, not {runs}")
    out = pathlib.Path(out)
    # The files travel with the tasks: a worker on another machine has none.
    config_text = pathlib.Path(config).read_text() if config is not None else None
    learner_text = pathlib.Path(learner).read_text() if learner is not None else None
    for path in (config, learner):
        if path is not None:
            _native.check_config(str(path))
    options = dict(
        runs=runs,
        seed=seed,
        seconds=seconds,
        fig2_refit_every=fig2_refit_every,
        cache=str(pathlib.Path(cache).absolute()),
        jobs=cpus_per_task,
        dpi=dpi,
        # The report names the files the user gave, not the workers' copies.
        config_as=str(config) if config is not None else None,
        learner_as=str(learner) if learner is not None else None,
    )
    if not ray.is_initialized():
        ray.init(address=address)
    task = ray.remote(num_cpus=cpus_per_task)(_slice)
    pending = [
        task.remote(experiment, k, shards, options, config_text, learner_text)
        for k in range(1, shards + 1)
    ]
    folders = []
    for k, files in enumerate(ray.get(pending), start=1):
        folder = out / "shards" / str(k)
        for name, data in files.items():
            path = folder / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        folders.append(str(folder))
    return _native.merge_experiments(folders, str(out), cache=options["cache"], dpi=dpi)


def main(argv: Optional[Sequence[str]] = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m blimp_rl.sweep",
        description="Run a blimp experiment as Ray tasks, one per slice of its runs, and merge them.",
    )
    parser.add_argument("experiment", choices=EXPERIMENTS)
    parser.add_argument("--shards", type=int, required=True, help="slices, one Ray task each")
    parser.add_argument("--out", type=pathlib.Path, required=True, help="output folder")
    parser.add_argument("--runs", type=int, default=10, help="independent runs (seeds seed, seed+1, ...)")
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument("--seconds", type=float, default=None, help="learning seconds of every run")
    parser.add_argument("--config", type=pathlib.Path, default=None, help="TOML over the paper preset")
    parser.add_argument("--learner", type=pathlib.Path, default=None, help="TOML of the learner beside the paper's")
    parser.add_argument("--fig2-refit-every", type=int, default=2000)
    parser.add_argument("--cache", type=pathlib.Path, default=pathlib.Path(_native.DEFAULT_CACHE_DIR),
                        help="DP cache folder on every worker")
    parser.add_argument("--dpi", type=int, default=100)
    parser.add_argument("--address", default=None, help="Ray cluster address (default: a local Ray)")
    parser.add_argument("--cpus-per-task", type=int, default=1)
    args = parser.parse_args(argv)
    try:
        done = run_sharded(
            args.experiment,
            args.out,
            shards=args.shards,
            runs=args.runs,
            seed=args.seed,
            seconds=args.seconds,
            config=args.config,
            learner=args.learner,
            fig2_refit_every=args.fig2_refit_every,
            cache=args.cache,
            dpi=args.dpi,
            address=args.address,
            cpus_per_task=args.cpus_per_task,
        )
    except (ValueError, OSError) as error:
        parser.exit(2, f"error: {error}\n")
    for name, finding, wall in done:
        print(f"{name}: {finding} ({wall:.0f} s over the slices)")
    print(f"wrote {len(done)} experiment(s) to {args.out}")


if __name__ == "__main__":
    main()
