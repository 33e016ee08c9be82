# training/checkpoints/p29_prior_f16.safetensors is in the history at 440ba52 (git show 440ba52:training/checkpoints/p29_prior_f16.safetensors > FILE)
# Session 44: p30 (p29 + 30 minutes on the fresh stream) alone and in the mean of v5, p29 and p30.
while [ ! -f /tmp/s44/p30.done ]; do sleep 10; done
cd /work/main
mkdir -p /tmp/s44/e_p30 /tmp/s44/e_soup3
cp /tmp/s44/p30_prior_f16.safetensors /tmp/s44/e_p30/fuser_small_prior.safetensors
PYTHONPATH=training /usr/bin/python3 -m fuser_train.average --f16 --out /tmp/s44/e_soup3/fuser_small_prior.safetensors \
  models/fuser_small_prior.safetensors training/checkpoints/p29_prior_f16.safetensors /tmp/s44/p30_prior_f16.safetensors
H="/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser --threads 2 --models /tmp/s44/e_p30,/tmp/s44/e_soup3"
$H --seeds 900000200-900000229 --out /tmp/s44/p30_200.md > /tmp/s44/p30_200.log 2>&1
$H --seeds 900000300-900000329 --out /tmp/s44/p30_300.md > /tmp/s44/p30_300.log 2>&1
$H --seeds 900000400-900000429 --scans 6 --synth-args "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20" --out /tmp/s44/p30_400.md > /tmp/s44/p30_400.log 2>&1
cd bench
for s in 200 300 400; do
  for c in e_p30 e_soup3; do
    echo "== $s $c vs v5"; /usr/bin/python3 heldout_paired.py /tmp/s43/p28_$s.md.json models ../../tmp/s44/$c --candidate-table /tmp/s44/p30_$s.md.json --methods fuser
  done
  echo "== $s e_p30 vs p29"; /usr/bin/python3 heldout_paired.py /tmp/s44/p29_$s.md.json ../../tmp/s44/e_p29 ../../tmp/s44/e_p30 --candidate-table /tmp/s44/p30_$s.md.json --methods fuser
done > /tmp/s44/paired30.txt 2>&1
echo done > /tmp/s44/evalp30.done
