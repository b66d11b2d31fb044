#!/usr/bin/env python3
"""The table of BENCHMARKS.md from the outputs of scripts/identify-variants.sh.

Each quantity's error against the truth, with the fit's own two-sigma bound
(Cramér-Rao) beside it where the quantity is one fitted parameter. The link's
true delay is measured from the server's log (`--truth` of sim-server): the
time a command took from the controller's decision to the simulated motors,
on the clock `blimp identify` puts the readings on.
"""
import csv
import json
import math
import statistics
import sys
import tomllib
from pathlib import Path

out = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/identify-variants")
names = [f"{b}-{s}" for b in ("large-heavy", "small-light", "leaky-payload") for s in ("clean", "faulty")]
# The fitted parameter behind each quantity (a force per mass has the force's relative sigma).
PARAMETER = {
    "trim / mass": "sim.hull.trim_net_lift_n",
    "lift drift / mass": "sim.scenario.lift_drift_n_per_s",
    "full thrust / mass": "sim.motors.max_thrust_per_motor_n",
    "reverse thrust ratio": "sim.motors.reverse_thrust_ratio",
    "dead zone": "sim.motors.dead_zone",
    "motor lag": "sim.motors.lag_s",
    "gust force / mass": "sim.gust.force_std_n",
    "gust correlation time": "sim.gust.correlation_time_s",
    "reading noise": "sim.sensor.noise_std_m",
}


def rows_of(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def alignment(run: Path, served: Path):
    """The readings, the served ticks, the readings' offset onto the
    controller's clock, and the shift from the gondola's stamps to the
    server's clock (which runs from its start; the stamps from the hello),
    found as the one that puts the served heights on the readings."""
    readings = rows_of(run / "readings.csv")
    offset = statistics.median(float(r["flight_t_s"]) - float(r["vehicle_t_s"]) for r in readings)
    ticks = rows_of(served)
    height = {round(10 * float(r["t_s"])): float(r["height_m"]) for r in ticks}
    best = None
    for shift in range(0, 600):
        errors = [abs(height[k] - float(r["range_m"]))
                  for r in readings[::5] if r["range_m"] and r["outcome"] == "accepted"
                  for k in [round(10 * float(r["vehicle_t_s"])) + shift] if k in height]
        if len(errors) > 50 and (best is None or statistics.median(errors) < best[0]):
            best = (statistics.median(errors), shift / 10)
    return readings, ticks, offset, best[1]


def mean_lift_ratio(aligned, truth: dict) -> float:
    """The net lift the airborne flight met on average, over the trim at
    switch-on: a constant-trim model fits that mean when the drift and the
    payload steps are not identified."""
    hull, scenario = truth["sim"]["hull"], truth["sim"].get("scenario", {})
    trim = hull["trim_net_lift_n"]
    drift = scenario.get("lift_drift_n_per_s", 0.0)
    drift_from = scenario.get("lift_drift_from_s", 0.0)
    steps = scenario.get("payload_steps", [])
    airborne = airborne_times_s(aligned)
    lifts = [trim + drift * max(0.0, t - drift_from) + sum(s["delta_lift_n"] for s in steps if t >= s["t_s"])
             for t in airborne]
    return statistics.mean(lifts) / trim


def airborne_times_s(aligned):
    """The server-clock times of the readings taken in the air (over 0.3 m)."""
    readings, _, _, shift_s = aligned
    return [float(r["vehicle_t_s"]) + shift_s for r in readings
            if r["range_m"] and float(r["range_m"]) > 0.3]


def draught_met(aligned, truth: dict):
    """The gust force the airborne flight met (the server's log, from the
    first reading in the air to the last), against the gust process's own
    statistics: its RMS over the stationary standard deviation, its
    correlation time (from the lag-one autocorrelation of the 0.1 s ticks,
    the maximum-likelihood estimate for a zero-mean Ornstein-Uhlenbeck
    process) over the configured one, and its mean in newtons (a constant
    force like the trim, which one flight cannot tell from it). One flight
    meets one realisation, and a fit can know no more of the process than
    that."""
    _, ticks, _, _ = aligned
    airborne = airborne_times_s(aligned)
    first, last = min(airborne), max(airborne)
    gust = [float(r["gust_force_n"]) for r in ticks if first <= float(r["t_s"]) <= last]
    square = sum(g * g for g in gust)
    rho = sum(a * b for a, b in zip(gust, gust[1:])) / square
    tick_s = float(ticks[1]["t_s"]) - float(ticks[0]["t_s"])
    g = truth["sim"]["gust"]
    rms = (square / len(gust)) ** 0.5
    return (rms / g["force_std_n"], -tick_s / math.log(rho) / g["correlation_time_s"],
            statistics.mean(gust))


def link_delay_s(aligned, run: Path) -> float:
    """Median time from a decision to the served motors, on identify's clock."""
    _, ticks, offset, shift_s = aligned
    t = [float(r["t_s"]) for r in ticks]
    u = [float(r["command"]) for r in ticks]
    delays, previous = [], None
    for r in rows_of(run / "trace.csv"):
        if r["action"] == "":
            continue
        decided, command = float(r["t_s"]), float(r["action"])
        if previous is not None and abs(command - previous) > 1e-9:
            k = next((k for k in range(1, len(t))
                      if t[k] - shift_s + offset >= decided - 0.05
                      and abs(u[k] - command) < 1e-9 and abs(u[k - 1] - command) > 1e-9), None)
            if k is not None:
                # A served row's command acted over the tick that ends at its time.
                delays.append(t[k] - 0.1 - shift_s + offset - decided)
        previous = command
    return statistics.median(delays)


rows = {}
for name in names:
    report = json.loads((out / f"{name}.identify.json").read_text())
    estimates = {e["key"]: e for e in report["estimates"]}
    col = {}
    for q in report["quantities"]:
        e = estimates.get(PARAMETER.get(q["quantity"], ""))
        two_sigma = (2 * e["std"] / abs(e["value"])) if e and e["std"] and e["value"] else None
        col[q["quantity"]] = (q["error"], two_sigma)
    truth = tomllib.loads((out / f"{name}.truth.toml").read_text())
    trim = next(q for q in report["quantities"] if q["quantity"] == "trim / mass")
    # Each fitted flight put on the server's clock once, for both measures.
    aligned = {s: (out / f"{name}-{s}", alignment(out / f"{name}-{s}", out / f"{name}-{s}.served.csv"))
               for s in (101, 102)}
    met = statistics.mean(mean_lift_ratio(a, truth) for _, a in aligned.values())
    col["trim / mass against the mean net lift the flights met"] = (
        trim["identified"] / (trim["truth"] * met) - 1, col["trim / mass"][1])
    # The draught the fitted flights met, pooled: RMS and correlation time
    # over the process's, and its mean.
    met_force, met_time, draught = (
        statistics.mean(m) for m in zip(*(draught_met(a, truth) for _, a in aligned.values())))
    lift_trim = truth["sim"]["hull"]["trim_net_lift_n"]
    col["trim / mass against the mean net lift and draught the flights met"] = (
        trim["identified"] / (trim["truth"] * (met + draught / lift_trim)) - 1, col["trim / mass"][1])
    col["  mean draught the flights met, mN"] = f"{1000 * draught:+.2f}"
    for quantity, ratio in (("gust force / mass", met_force), ("gust correlation time", met_time)):
        error, two_sigma = col[quantity]
        col[f"{quantity} against the draught the flights met"] = ((1 + error) / ratio - 1, two_sigma)
        col[f"  {quantity.split(' / ')[0]} the flights met / the process's"] = f"{ratio:.2f}"
    lag = next(q for q in report["quantities"] if q["quantity"] == "motor lag")
    delay = statistics.mean(link_delay_s(a, run) for run, a in aligned.values())
    response = next(q for q in report["quantities"] if q["quantity"] == "motor lag + delay")["identified"]
    lo, hi = report["response_time_range_s"]
    col["link delay, measured (s)"] = f"{delay:.2f}"
    col["delay fitted (s)"] = f"{report['delay_s']:.2f}"
    col["motor lag + delay / true lag + link delay"] = (response / (lag["truth"] + delay) - 1, None)
    col["  over the delays the flights cannot tell apart"] = (
        f"{100 * (lo / (lag['truth'] + delay) - 1):+.0f}% to {100 * (hi / (lag['truth'] + delay) - 1):+.0f}%")
    for v in report["validation"]:
        col[f"{v['horizon_s']:.0f} s prediction / true model's"] = f"{v['identified_rms_m'] / v['truth_rms_m']:.2f}x"
        col[f"{v['horizon_s']:.0f} s prediction, cm (true, default)"] = (
            f"{100 * v['identified_rms_m']:.1f} ({100 * v['truth_rms_m']:.1f}, {100 * v['base_rms_m']:.1f})")
    r = report["readings"]
    col["readings: false echoes, no echo, refused"] = f"{r['spikes']}, {r['missing']}, {r['refused']}"
    for c in ("pd2t2", "dp"):
        mine = json.loads((out / f"{name}.{c}-id.json").read_text())["mean"]
        true = json.loads((out / f"{name}.{c}-true.json").read_text())["mean"]
        col[f"{c} hold on the true blimp: identified / true, RMS (settled)"] = (
            f"{mine['rms_error_m'] / true['rms_error_m']:.3f} "
            f"({mine['rms_error_settled_m'] / true['rms_error_settled_m']:.2f})")
    rows[name] = col


def cell(v):
    if v is None:
        return "-"
    if isinstance(v, tuple):
        error, two_sigma = v
        if error is None:
            return "-" if two_sigma is None else f"- (+-{100 * two_sigma:.0f})"
        text = f"{100 * error:+.1f}%"
        return text if two_sigma is None else f"{text} (+-{100 * two_sigma:.0f})"
    return str(v)


keys = list(rows[names[0]].keys())
print("Error against the truth, (+-N): the fit's own two-sigma bound, %.\n")
print("| | " + " | ".join(names) + " |")
print("|---" * (len(names) + 1) + "|")
for k in keys:
    print(f"| {k} | " + " | ".join(cell(rows[n].get(k)) for n in names) + " |")
