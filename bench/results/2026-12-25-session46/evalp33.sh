# Session 46: p33 alone and mean(v6, p33), plain FUSER on the three held-out sets, paired against session 45's v6 rows.
while [ ! -f /tmp/s46/p33.done ]; do sleep 10; done
cd /work/main
mkdir -p /tmp/s46/e_p33 /tmp/s46/e_soup
cp /tmp/s46/p33_prior_f16.safetensors /tmp/s46/e_p33/fuser_small_prior.safetensors
PYTHONPATH=training /usr/bin/python3 -m fuser_train.average --f16 --out /tmp/s46/e_soup/fuser_small_prior.safetensors \
  models/fuser_small_prior.safetensors /tmp/s46/p33_prior_f16.safetensors
H="/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser --threads 2 --models /tmp/s46/e_p33,/tmp/s46/e_soup"
$H --seeds 900000200-900000229 --out /tmp/s46/p33_200.md > /tmp/s46/p33_200.log 2>&1
$H --seeds 900000300-900000329 --out /tmp/s46/p33_300.md > /tmp/s46/p33_300.log 2>&1
$H --seeds 900000400-900000429 --scans 6 --synth-args "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20" --out /tmp/s46/p33_400.md > /tmp/s46/p33_400.log 2>&1
cd bench
for s in 200 300 400; do
  for c in e_p33 e_soup; do
    echo "== $s $c vs v6"; /usr/bin/python3 heldout_paired.py /tmp/s45/p31_$s.md.json ../../tmp/s45/e_p31 ../../tmp/s46/$c --candidate-table /tmp/s46/p33_$s.md.json --methods fuser
  done
done > /tmp/s46/paired33.txt 2>&1
echo done > /tmp/s46/evalp33.done
