# windowed FUSER probe: run plain fuser on consecutive windows; compare in-window pair RR with full-sequence FUSER.
import sys, os, subprocess, numpy as np
data, W, S = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
B = "/work/main/build-foundation/bin"
def load(p):
    out = {}
    for l in open(p):
        r = l.split()
        if len(r) >= 17 and not l.startswith('#'):
            out[r[0].replace('.ply','')] = np.array(list(map(float, r[1:17]))).reshape(4,4)
    return out
gt = load(f"{data}/poses.txt"); names = sorted(gt); n = len(names)
full = f"/tmp/s42/full_{os.path.basename(os.path.dirname(data))}.txt"
if not os.path.exists(full):
    subprocess.run([f"{B}/fuser_align","--method","fuser","--threads","2","--quiet","--out",full,data],check=True)
pf = load(full)
def ok(P, a, b):
    G = np.linalg.inv(gt[a]) @ gt[b]; Q = np.linalg.inv(P[a]) @ P[b]; E = np.linalg.inv(G) @ Q
    ang = np.degrees(np.arccos(np.clip((np.trace(E[:3,:3])-1)/2,-1,1)))
    return ang < 15 and np.linalg.norm(E[:3,3]) < 0.3
tw = tf = cnt = 0
for s in range(0, n - W + 1, S):
    win = names[s:s+W]
    d = f"/tmp/s42/w/{s}"; os.makedirs(d, exist_ok=True)
    for m in win:
        if not os.path.exists(f"{d}/{m}.ply"): os.symlink(f"{data}/{m}.ply", f"{d}/{m}.ply")
    with open(f"{d}/poses.txt","w") as f:
        for m in win: f.write(m+".ply "+" ".join(f"{v:.17g}" for v in gt[m].ravel())+"\n")
    out = f"{d}/pred.txt"
    subprocess.run([f"{B}/fuser_align","--method","fuser","--threads","2","--quiet","--out",out,d],check=True)
    pw = load(out)
    a = sum(ok(pw, win[i], win[j]) for i in range(W) for j in range(i+1,W))
    b = sum(ok(pf, win[i], win[j]) for i in range(W) for j in range(i+1,W))
    m = W*(W-1)//2; tw += a; tf += b; cnt += m
    print(f"window {s}-{s+W-1}: windowed {100*a/m:.0f}%  full-seq {100*b/m:.0f}%")
print(f"total in-window pairs: windowed {100*tw/cnt:.1f}%  full-seq {100*tf/cnt:.1f}%")
