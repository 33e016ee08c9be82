import json, numpy as np
def load(m):
    return {r["step"]: r for r in map(json.loads, open(f"/tmp/s42/ab_{m}/log.jsonl")) if "loss" in r}
a, b = load("fp32"), load("bf16")
steps = sorted(set(a) & set(b))
print("| step | loss fp32 | loss bf16 | rot deg fp32 | rot deg bf16 | s/step fp32 | s/step bf16 |")
print("|---|---|---|---|---|---|---|")
for s in steps:
    print(f"| {s} | {a[s]['loss']:.4f} | {b[s]['loss']:.4f} | {a[s]['rot_deg']:.2f} | {b[s]['rot_deg']:.2f} | {a[s]['step_s']:.2f} | {b[s]['step_s']:.2f} |")
la = np.array([a[s]['loss'] for s in steps]); lb = np.array([b[s]['loss'] for s in steps])
print(f"\nmean loss over logged steps: fp32 {la.mean():.4f}, bf16 {lb.mean():.4f}; mean |diff| {np.abs(la-lb).mean():.4f}")
ta = [json.loads(l) for l in open("/tmp/s42/ab_fp32/log.jsonl") if '"loss"' in l][-1]["time"]
tb = [json.loads(l) for l in open("/tmp/s42/ab_bf16/log.jsonl") if '"loss"' in l][-1]["time"]
print(f"wall time to step {steps[-1]}: fp32 {ta:.0f} s, bf16 {tb:.0f} s ({ta/tb:.2f}x)")
