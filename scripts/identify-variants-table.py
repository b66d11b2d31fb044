#!/usr/bin/env python3
"""The table of BENCHMARKS.md from the outputs of scripts/identify-variants.sh."""
import json
import sys
from pathlib import Path

out = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/identify-variants")
names = [f"{b}-{s}" for b in ("large-heavy", "small-light", "leaky-payload") for s in ("clean", "faulty")]
rows = {}
for name in names:
    report = json.loads((out / f"{name}.identify.json").read_text())
    col = {q["quantity"]: q["error"] for q in report["quantities"]}
    for v in report["validation"]:
        col[f"{v['horizon_s']:.0f} s prediction / true model's"] = v["identified_rms_m"] / v["truth_rms_m"]
        col[f"{v['horizon_s']:.0f} s prediction, cm (true, default)"] = (
            f"{100 * v['identified_rms_m']:.1f} ({100 * v['truth_rms_m']:.1f}, {100 * v['base_rms_m']:.1f})")
    r = report["readings"]
    col["readings: false echoes, no echo, refused"] = f"{r['spikes']}, {r['missing']}, {r['refused']}"
    col["delay (s)"] = report["delay_s"]
    for c in ("pd2t2", "dp"):
        mine = json.loads((out / f"{name}.{c}-id.json").read_text())["mean"]
        true = json.loads((out / f"{name}.{c}-true.json").read_text())["mean"]
        col[f"{c} hold on the true blimp: identified / true, RMS (settled)"] = (
            f"{mine['rms_error_m'] / true['rms_error_m']:.3f} "
            f"({mine['rms_error_settled_m'] / true['rms_error_settled_m']:.2f})")
    rows[name] = col
keys = list(rows[names[0]].keys())
print("| | " + " | ".join(names) + " |")
print("|---" * (len(names) + 1) + "|")
for k in keys:
    cells = []
    for n in names:
        v = rows[n].get(k)
        if v is None:
            cells.append("-")
        elif isinstance(v, float) and "error" not in k and "delay" not in k and "/" in k and "true model" in k:
            cells.append(f"{v:.2f}x")
        elif isinstance(v, float) and k != "delay (s)":
            cells.append(f"{100 * v:+.1f}%")
        else:
            cells.append(str(v))
    print(f"| {k} | " + " | ".join(cells) + " |")
