# Per-scan rotation (deg) and translation (m) error of pose files against a ground-truth poses.txt
# (scan -> world, same gauge): python3 perscan.py GT.txt PRED.txt [PRED2.txt ...]
import numpy as np, sys
def load(f):
    d={}
    for l in open(f):
        t=l.split()
        if not t or t[0].startswith('#'): continue
        d[t[0].replace('.ply','')]=np.array(list(map(float,t[1:17]))).reshape(4,4)
    return d
gt=load(sys.argv[1]); 
for f in sys.argv[2:]:
    est=load(f); print(f)
    for k in sorted(gt):
        E=np.linalg.inv(gt[k])@est[k]
        re=np.degrees(np.arccos(np.clip((np.trace(E[:3,:3])-1)/2,-1,1))); te=np.linalg.norm(E[:3,3])
        print(f"  {k} RE {re:7.2f} TE {te:6.3f}")
