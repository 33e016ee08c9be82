import sys, subprocess, numpy as np, os, re, json, glob
env = dict(os.environ, FUSER_DBG="1")
rows = []
for d in sorted(glob.glob("/tmp/held/seed*")):
    seq = int(d.split("seed")[1][:9]) % 1000
    out = subprocess.run(["/tmp/bin_dbg/fuser_align","--method","fuser+icp","--threads","2","--quiet","--out",f"/tmp/s42/g/{seq}.txt",d],env=env,capture_output=True,text=True).stderr
    gt = {}
    for l in open(f"{d}/poses.txt"):
        r = l.split(); gt[int(r[0][5:8])] = np.array(list(map(float,r[1:17]))).reshape(4,4)
    G0 = np.linalg.inv(gt[0]); rnd = 0; votes = []
    for l in re.findall(r"DBG[A-Z]+[^\n]*", out):
        t = l.split()
        if t[0] == "DBGROUNDEND": rnd += 1; continue
        if t[0] == "DBGPICK":
            j, i = int(t[4]), int(t[6])
            for v in votes:
                if v["round"] == rnd and v["j"] == j and v["i"] == i: v["picked"] = 1
            continue
        j=int(t[2]); i=int(t[4])
        P = np.eye(4); P[:3,:4] = np.array(list(map(float,t[18:30]))).reshape(3,4)
        G = G0 @ gt[j]; E = np.linalg.inv(G) @ P
        ang = float(np.degrees(np.arccos(np.clip((np.trace(E[:3,:3])-1)/2,-1,1))))
        votes.append(dict(seq=seq, round=rnd, j=j, i=i, comp=int(t[6]), score=float(t[8]), support=float(t[10]), trusted=int(t[12]),
                          turn=float(t[14]), agreed=int(t[16]), err=ang, terr=float(np.linalg.norm(G[:3,3]-P[:3,3])), picked=0))
    rows += votes
    print(seq, len(votes), flush=True)
json.dump(rows, open("/tmp/s42/votes.json","w"))
