import sys, glob, json, numpy as np, pcl_fuser as pf
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
K = int(sys.argv[1]); deg = float(sys.argv[2]); seeds = range(int(sys.argv[3]), int(sys.argv[4]) + 1)
reg = pf.Registration(method="fuser", threads=1)
def overlap_score(clouds, poses, voxel=0.05, d=0.05):
    pts = []
    for c, T in zip(clouds, poses):
        s = c[np.random.default_rng(0).choice(len(c), min(len(c), 3000), replace=False)]
        pts.append(s @ T[:3, :3].T + T[:3, 3])
    trees = [cKDTree(p) for p in pts]
    tot = 0.0
    for i in range(len(pts)):
        best = np.zeros(len(pts[i]), bool)
        for j in range(len(pts)):
            if i == j: continue
            dd, _ = trees[j].query(pts[i], distance_upper_bound=d)
            best |= np.isfinite(dd)
        tot += best.mean()
    return tot / len(pts)
rows = []
for s in seeds:
    folder = f"/tmp/held/seed{s}_n8"
    names, clouds = pf.load_scan_folder(folder)
    _, gt = pf.read_poses(folder + "/poses.txt")
    rng = np.random.default_rng(s)
    cand = []
    for k in range(K):
        R = [np.eye(3) if k == 0 else Rotation.from_rotvec(Rotation.random(random_state=int(rng.integers(1<<30))).as_rotvec() / np.pi * np.deg2rad(deg) * rng.uniform(0, 1)).as_matrix() for _ in clouds]
        rc = [c @ r.T for c, r in zip(clouds, R)]
        res = reg.register(rc)
        P = np.array(res.poses)
        for i in range(len(P)):
            A = np.eye(4); A[:3, :3] = R[i]; P[i] = P[i] @ A
        rr = pf.evaluate(P, gt)["all"]["rr"]
        cand.append((rr, overlap_score(clouds, P)))
    rows.append(cand)
    print(s, [(round(a, 3), round(b, 3)) for a, b in cand], flush=True)
rr = np.array([[c[0] for c in r] for r in rows]); sc = np.array([[c[1] for c in r] for r in rows])
print("single", rr[:, 0].mean(), "mean-of-cands", rr.mean(), "oracle", rr.max(1).mean(), "score-selected", rr[np.arange(len(rr)), sc.argmax(1)].mean())
