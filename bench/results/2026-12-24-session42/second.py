# For each held-out sequence: fuser+icp and fuser-df+icp (fuser+icp --surrogate), their warnings, RR.
import subprocess, glob, json, re, os
B = "/work/main/build-foundation/bin"; SUR = "/work/main/models/fuser_small_surrogate.safetensors"
rows = {}
if os.path.exists("/tmp/s42/second.json"): rows = json.load(open("/tmp/s42/second.json"))
for d in sorted(glob.glob("/tmp/held/seed*")):
    seq = d.split("seed")[1][:9]
    if seq in rows: continue
    row = {}
    for tag, extra in (("F", []), ("D", ["--surrogate", SUR])):
        out = f"/tmp/s42/sec/{seq}_{tag}.txt"
        p = subprocess.run([f"{B}/fuser_align", "--method", "fuser+icp", "--threads", "2", "--out", out, *extra, d], capture_output=True, text=True)
        warn = [l for l in p.stderr.splitlines() if "warning" in l]
        m = re.search(r"accepted-edge overlap ([0-9.eE+-]+) vs ([0-9.eE+-]+)", p.stderr)
        ev = subprocess.run([f"{B}/fuser_eval", "--data", d, "--pred", out], capture_output=True, text=True).stdout
        rr = float(re.search(r"RR % \(RE<15deg, TE<0.30m\)\s+([0-9.]+)", ev).group(1))
        row[tag] = dict(rr=rr, own=float(m.group(1)) if m else None, alt=float(m.group(2)) if m else None,
                        took_alt="classical-sparse's poses returned" in p.stderr, warnings=warn)
    rows[seq] = row
    json.dump(rows, open("/tmp/s42/second.json", "w"))
    print(seq, row["F"]["rr"], row["F"]["own"], row["F"]["alt"], "|", row["D"]["rr"], row["D"]["own"], row["D"]["alt"], flush=True)
