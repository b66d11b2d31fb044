"""GP Monte Carlo against Stable-Baselines3's SAC and PPO on
``BlimpAltitudeEnv`` (the benchmark is not run in CI, its bookkeeping is
tested; needs ``stable-baselines3`` and torch, and matplotlib for the
figure).

    pip install ./python stable-baselines3 matplotlib
    OMP_NUM_THREADS=1 python python/benchmarks/compare_sb3.py --out runs/compare-sb3

By default the report seeds of BENCHMARKS.md (6000-6009) and every method:
about 4.5 hours of CPU, 3 of them SAC at its defaults; ``--methods`` and
``--seeds`` split it over processes, ``--merge`` puts the parts together.

Each method learns online on the default simulator from switch-on (SB3's
agents with their default hyperparameters, and ``sac-tuned`` and
``ppo-tuned`` with the one tuning in ``TUNED``; GP Monte Carlo with
``blimp learn``'s defaults). After 120, 300, 1,000, 3,000 and 10,000 s of
simulated flight (steps of the default control period, 0.5 s) its frozen policy flies
the hold of ``blimp learn`` (180 s from 0.5 m, on the run's seed) and is
scored against PD^2-T_2 on the same disturbances. GP Monte Carlo learns
each budget from scratch (as ``blimp learn --seconds T`` does); SAC and PPO
learn on through the budgets. Writes ``results.json``, ``table.md`` and
``ratio.png`` to ``--out``.
"""

import argparse
import json
import pathlib
import time

import numpy as np

from blimp_rl import BlimpAltitudeEnv, GpMonteCarlo, default_control_period_s, hold

BUDGETS_S = [120, 300, 1000, 3000, 10000]


def gp_monte_carlo(seed, budgets):
    rows = []
    for budget in budgets:
        start, start_cpu = time.perf_counter(), time.process_time()
        learner = GpMonteCarlo(seed=seed)
        learner.learn(BlimpAltitudeEnv(), seconds=budget)
        learner.freeze()
        wall_budget = time.perf_counter() - start
        cpu_budget = time.process_time() - start_cpu
        scored = hold(lambda o, i: learner.act(o, i, np.float64), seed)
        steps = int(round(budget / learner.control_period_s))
        rows.append(dict(budget_s=budget, steps_seen=steps, ratio=scored["ratio"],
                         rms_m=scored["rms_error_m"], collisions=scored["collisions"],
                         learn_wall_s=wall_budget, learn_cpu_s=cpu_budget))
    return rows


# One tuning per agent, chosen before any report seed was run (on
# development seed 100, at 1,000 and 3,000 s) from what the task is: its
# reward looks a few seconds ahead (GP Monte Carlo discounts by 0.6 per
# second by default, presets/paper.toml by 0.8), so SB3's default discount
# of 0.99 (a 100-step horizon) is long; and PPO's default rollout of 2,048
# steps means no update at all within 1,000 s of flight. At the 0.5 s
# control period every method here decides at, a gamma of 0.9 per step is
# 0.81 per second.
TUNED = {
    "sac-tuned": ("sac", dict(gamma=0.9, learning_rate=1e-3, policy_kwargs=dict(net_arch=[64, 64]))),
    "ppo-tuned": ("ppo", dict(gamma=0.9, gae_lambda=0.9, n_steps=128, batch_size=32,
                               learning_rate=1e-3, policy_kwargs=dict(net_arch=[64, 64]))),
}


def sb3_agent(name, seed, budgets, torch_threads):
    import torch
    from stable_baselines3 import PPO, SAC

    # One core by default, as GP Monte Carlo learns on one: the CPU times
    # compare, and runs split over processes do not fight for the cores.
    torch.set_num_threads(torch_threads)

    base, hyperparameters = TUNED.get(name, (name, {}))
    algorithm = {"sac": SAC, "ppo": PPO}[base]
    env = BlimpAltitudeEnv()
    model = algorithm("MlpPolicy", env, seed=seed, verbose=0, device="cpu", **hyperparameters)
    rows, wall, cpu = [], 0.0, 0.0
    for budget in budgets:
        start, start_cpu = time.perf_counter(), time.process_time()
        steps = int(round(budget / env.control_period_s))
        if model.num_timesteps < steps:
            model.learn(total_timesteps=steps - model.num_timesteps, reset_num_timesteps=False)
        wall += time.perf_counter() - start
        cpu += time.process_time() - start_cpu
        scored = hold(lambda o, i: model.predict(o, deterministic=True)[0], seed)
        # PPO collects whole rollouts (2,048 steps by default) before it
        # stops, so it may have seen more flight than the budget.
        rows.append(dict(budget_s=budget, steps_seen=int(model.num_timesteps), ratio=scored["ratio"],
                         rms_m=scored["rms_error_m"], collisions=scored["collisions"],
                         learn_wall_s=wall, learn_cpu_s=cpu))
    return rows


def seed_list(seeds):
    """Seeds as a reader scans them: runs of consecutive seeds as ``a-b``."""
    seeds, spans = sorted(seeds), []
    for seed in seeds:
        if spans and seed == spans[-1][1] + 1:
            spans[-1][1] = seed
        else:
            spans.append([seed, seed])
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in spans)


def learning_time(method, rows, key):
    """A run's learning time over all its budgets (``key``: wall or CPU):
    GP Monte Carlo learns every budget from scratch, so the sum; SB3's
    agents learn on through them, so the last budget's."""
    times = [row.get(key, float("nan")) for row in rows]
    return sum(times) if method == "gp-mc" else times[-1]


def merged(folders, budgets):
    """The runs of several results.json, one per method and seed, with the
    rows of each budget in ``budgets`` (a budget measured twice keeps the
    later folder's row); a run missing a budget is an error naming it."""
    runs = {}
    for folder in folders:
        for method, method_runs in json.loads((folder / "results.json").read_text()).items():
            for run in method_runs:
                slot = runs.setdefault((method, run["seed"]), dict(rows={}))
                for row in run["rows"]:
                    slot["rows"][row["budget_s"]] = row
    results = {}
    for (method, seed), slot in runs.items():
        missing = [b for b in budgets if b not in slot["rows"]]
        if missing:
            raise SystemExit(f"{method} seed {seed} has no row for budget(s) {missing}")
        rows = [slot["rows"][b] for b in budgets]
        results.setdefault(method, []).append(
            dict(seed=seed, rows=rows, wall_s=learning_time(method, rows, "learn_wall_s"),
                 cpu_s=learning_time(method, rows, "learn_cpu_s")))
    return results


def table(results, budgets):
    """The Markdown table of ``results`` (method -> runs, as results.json
    holds them): per method and budget the median ratio and its range over
    seeds and the holds' contacts summed over seeds; the learning time per
    seed."""
    lines = ["| method (seeds) | " + " | ".join(f"{b:,} s" for b in budgets)
             + " | contacts in the holds, per budget | learning wall / CPU time (all budgets, median per seed) |",
             "|---|" + "---|" * len(budgets) + "---|---|"]
    # Steps, not seconds: a method that learned from more flight than the
    # budget (PPO finishes its rollout) says how much more.
    budget_steps = [round(b / default_control_period_s()) for b in budgets]
    for method, runs in results.items():
        cells = []
        for k in range(len(budgets)):
            ratios = [run["rows"][k]["ratio"] for run in runs]
            cells.append(f"{np.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f})")
        contacts = " / ".join(str(sum(run["rows"][k]["collisions"] for run in runs))
                              for k in range(len(budgets)))
        wall = np.median([run["wall_s"] for run in runs])
        cpu = np.median([run.get("cpu_s", float("nan")) for run in runs])
        lines.append(f"| {method} ({seed_list(run['seed'] for run in runs)}) | " + " | ".join(cells)
                     + f" | {contacts} | {wall:.0f} s / {cpu:.0f} s |")
        seen = [max(run["rows"][k]["steps_seen"] for run in runs) for k in range(len(budgets))]
        if seen != budget_steps:
            lines.append(f"| {method}: steps learned from | " + " | ".join(f"{s:,}" for s in seen) + " | | |")
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(6000, 6010)))
    parser.add_argument("--budgets", type=int, nargs="+", default=BUDGETS_S)
    parser.add_argument("--methods", nargs="+", default=["gp-mc", "sac", "ppo", *TUNED],
                        choices=["gp-mc", "sac", "ppo", *TUNED])
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/compare-sb3"))
    parser.add_argument("--torch-threads", type=int, default=1,
                        help="threads torch may use for SAC and PPO (default 1, as GP Monte Carlo)")
    parser.add_argument("--merge", type=pathlib.Path, nargs="+", default=[],
                        help="instead of learning, merge the results.json of these folders "
                             "(runs split by method, seed or budget) into one table and figure "
                             "over --budgets")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    results = {}
    if args.merge:
        results = merged(args.merge, args.budgets)
    for method in [] if args.merge else args.methods:
        for seed in args.seeds:
            if method == "gp-mc":
                rows = gp_monte_carlo(seed, args.budgets)
            else:
                rows = sb3_agent(method, seed, args.budgets, args.torch_threads)
            wall, cpu = (learning_time(method, rows, key) for key in ("learn_wall_s", "learn_cpu_s"))
            results.setdefault(method, []).append(dict(seed=seed, rows=rows, wall_s=wall, cpu_s=cpu))
            print(method, seed, [round(r["ratio"], 2) for r in rows],
                  f"{wall:.0f} s wall, {cpu:.0f} s CPU", flush=True)
            (args.out / "results.json").write_text(json.dumps(results, indent=1))
    if args.merge:
        (args.out / "results.json").write_text(json.dumps(results, indent=1))
    text = table(results, args.budgets)
    (args.out / "table.md").write_text(text)
    print(text, end="")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import matplotlib.ticker

        fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
        for method, runs in results.items():
            ratios = np.array([[r["ratio"] for r in run["rows"]] for run in runs])
            ax.plot(args.budgets, np.median(ratios, axis=0), marker="o", label=f"{method} ({len(runs)} seeds)")
            ax.fill_between(args.budgets, ratios.min(axis=0), ratios.max(axis=0), alpha=0.15)
        ax.axhline(1.0, color="grey", lw=0.8, ls="--", label="PD$^2$-T$_2$ (parity)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(args.budgets, [f"{b:,}" for b in args.budgets])
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ticks = [1, 1.5, 2, 3, 5, 10]
        ax.set_yticks(ticks, [f"{t:g}" for t in ticks])
        ax.yaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ax.set_xlabel("simulated flight learned from (s)")
        ax.set_ylabel("hold RMS / PD$^2$-T$_2$'s")
        ax.set_title("Hold after learning: median and range over seeds")
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.out / "ratio.png")
    except ImportError:
        print("matplotlib not installed: no figure")


if __name__ == "__main__":
    main()
