# plain FUSER on held-out rooms 200-229: as generated, and with every scan cropped to range < R
cd /work/main
R=${R:-3.5}
for s in $(seq 900000200 900000229); do
  src=/tmp/held/seed${s}_n8; dst=/tmp/s47/crop$R/seed$s
  [ -f $dst/poses.txt ] || PYTHONPATH=training /usr/bin/python3 -c "
import sys, numpy as np
from fuser_train.data import load_folder, save_folder, Sequence
q = load_folder('$src'); R = float('$R')
cl = [c[np.linalg.norm(c, axis=1) < R] for c in q.clouds]
save_folder(Sequence(cl, q.poses, q.names), '$dst', 'cropped to range < %g m\n' % R)"
  for v in orig crop; do
    f=$src; [ $v = crop ] && f=$dst
    ./build-foundation/bin/fuser_align --method fuser --threads 1 --quiet --out /tmp/s47/pred_$v.txt $f
    ./build-foundation/bin/fuser_eval --data $src --pred /tmp/s47/pred_$v.txt --json /tmp/s47/ev_$v.json --quiet
    /usr/bin/python3 -c "import json; a=json.load(open('/tmp/s47/ev_$v.json'))['prediction']['all']; print('$s $v', a['rr'], a['median_re_deg'], a['median_te_m'])"
  done
done
