# Session 48: p34 (p33 + 90 min on lineage_near), mean(v6, p34), p33 and the shipped v6, plain FUSER on the four
# held-out sets in one run each (same sequences, same labels), then paired tables: p34 and the soup against v6
# and against p33, per set and pooled.
while [ ! -f /tmp/s48/p34.done ]; do sleep 10; done
cd /work/main
mkdir -p /tmp/s48/e_p34 /tmp/s48/e_soup34
cp /tmp/s48/p34_prior_f16.safetensors /tmp/s48/e_p34/fuser_small_prior.safetensors
PYTHONPATH=training /usr/bin/python3 -m fuser_train.average --f16 --out /tmp/s48/e_soup34/fuser_small_prior.safetensors \
  models/fuser_small_prior.safetensors /tmp/s48/p34_prior_f16.safetensors
for set in rooms fresh fragments near; do
  /usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser --threads 2 \
    --models models,/tmp/s46/e_p33,/tmp/s48/e_p34,/tmp/s48/e_soup34 --set $set --out /tmp/s48/p34_$set.md > /tmp/s48/p34_$set.log 2>&1
done
cd bench
T=/tmp/s48/p34_rooms.md.json,/tmp/s48/p34_fresh.md.json,/tmp/s48/p34_fragments.md.json,/tmp/s48/p34_near.md.json
for pair in "models ../../tmp/s48/e_p34" "models ../../tmp/s48/e_soup34" "../../tmp/s46/e_p33 ../../tmp/s48/e_p34"; do
  echo "== $pair"; /usr/bin/python3 heldout_paired.py $T $pair --methods fuser
done > /tmp/s48/paired34.txt 2>&1
echo done > /tmp/s48/evalp34.done
