# windowed FUSER layout: run fuser on windows of W consecutive scans (stride S), chain them by shared scans
import sys, os, subprocess, numpy as np
data, W, S, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
B = "/work/main/build-foundation/bin"
def load(p):
    o = {}
    for l in open(p):
        r = l.split()
        if len(r) >= 17 and not l.startswith('#'): o[r[0].replace('.ply','')] = np.array(list(map(float, r[1:17]))).reshape(4,4)
    return o
names = sorted(f[:-4] for f in os.listdir(data) if f.startswith("scan_") and f.endswith(".ply")); n = len(names)
starts = list(range(0, max(n - W, 0) + 1, S))
if starts[-1] + W < n: starts.append(n - W)
glob = {}
tmp = f"/tmp/s42/st_{os.getpid()}"
def rot_err(A, B):
    E = A[:3,:3].T @ B[:3,:3]; return np.degrees(np.arccos(np.clip((np.trace(E)-1)/2,-1,1)))
for s in starts:
    win = names[s:s+W]; d = f"{tmp}/{s}"; os.makedirs(d, exist_ok=True)
    for m in win:
        if not os.path.exists(f"{d}/{m}.ply"): os.symlink(f"{data}/{m}.ply", f"{d}/{m}.ply")
    subprocess.run([f"{B}/fuser_align","--method","fuser","--threads","2","--quiet","--out",f"{d}/p.txt",d],check=True)
    P = load(f"{d}/p.txt")
    shared = [m for m in win if m in glob]
    if not shared: G = np.eye(4)
    else:
        cands = [glob[m] @ np.linalg.inv(P[m]) for m in shared]
        best = max(cands, key=lambda c: sum(rot_err(c, o) < 10 for o in cands))
        G = best
    for m in win:
        if m not in glob: glob[m] = G @ P[m]
ref = np.linalg.inv(glob[names[0]])
with open(out, "w") as f:
    for m in names: f.write(m + " " + " ".join(f"{v:.9g}" for v in (ref @ glob[m]).ravel()) + "\n")
