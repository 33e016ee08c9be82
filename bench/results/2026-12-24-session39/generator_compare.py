"""Session 39: which benchmark sequences the re-draw of frames that see nothing changes.
Hashes every cloud and pose of the held-out sets (200-229, 300-329, fragments 400-429) and the long
sequences, with the generator before the change ("old": a copy of training/fuser_train with synth.py
from 9523075 under /tmp/oldgen) or the checkout's ("new"):
    git show 9523075:training/fuser_train/synth.py > /tmp/oldgen/fuser_train/synth.py  (after cp -r)
    /usr/bin/python3 generator_compare.py old|new
Output per sequence: seed, scans, hash, fewest points in a scan (generator_compare.txt)."""
import sys, hashlib, importlib, numpy as np
which = sys.argv[1]  # old | new
sys.path.insert(0, '/tmp/oldgen' if which == 'old' else '/work/main/training')
from fuser_train.synth import generate_sequence
specs = []
for s in range(900000200, 900000230): specs.append((s, 8, {}))
for s in range(900000300, 900000330): specs.append((s, 8, {}))
for s in range(900000400, 900000430): specs.append((s, 6, dict(mode='scan', frame_gap=(1.0, 2.5), fragment_frames=(8, 20))))
for s in (900000060, 900000061, 900000062, 900000063, 900000064, 900000065): specs.append((s, 60 if s < 900000063 else 48 if s == 900000063 else 30 if s==900000064 else 40, dict(mode='loop')))
for s in (900000461, 900000462): specs.append((s, 40, dict(mode='scan', frame_gap=(1.0, 2.5), fragment_frames=(8, 20))))
for seed, n, kw in specs:
    q = generate_sequence(seed, n, **kw)
    h = hashlib.sha1()
    for c in q.clouds: h.update(np.ascontiguousarray(c).tobytes())
    h.update(np.ascontiguousarray(q.poses).tobytes())
    print(seed, n, h.hexdigest()[:12], min(len(c) for c in q.clouds), flush=True)
