# Session 44: p29 (p28's recipe with --pool-refresh 1) alone and in means with the shipped prior v5.
# v5's rows come from session 43's tables on the same sequences (heldout.py is deterministic).
while [ ! -f /tmp/s44/p29.done ]; do sleep 10; done
cd /work/main
mkdir -p /tmp/s44/e_p29 /tmp/s44/e_soup6 /tmp/s44/e_soup2
cp /tmp/s44/p29_prior_f16.safetensors /tmp/s44/e_p29/fuser_small_prior.safetensors
V=models/fuser_small_prior.safetensors P=/tmp/s44/p29_prior_f16.safetensors
PYTHONPATH=training /usr/bin/python3 -m fuser_train.average --f16 --out /tmp/s44/e_soup6/fuser_small_prior.safetensors $V $V $V $V $V $P
PYTHONPATH=training /usr/bin/python3 -m fuser_train.average --f16 --out /tmp/s44/e_soup2/fuser_small_prior.safetensors $V $P
M=/tmp/s44/e_p29,/tmp/s44/e_soup6,/tmp/s44/e_soup2
H="/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser --threads 2 --models $M"
$H --seeds 900000200-900000229 --out /tmp/s44/p29_200.md > /tmp/s44/p29_200.log 2>&1
$H --seeds 900000300-900000329 --out /tmp/s44/p29_300.md > /tmp/s44/p29_300.log 2>&1
$H --seeds 900000400-900000429 --scans 6 --synth-args "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20" --out /tmp/s44/p29_400.md > /tmp/s44/p29_400.log 2>&1
cd bench
for s in 200 300 400; do
  for c in e_p29 e_soup6 e_soup2; do
    echo "== $s $c vs v5"; /usr/bin/python3 heldout_paired.py /tmp/s43/p28_$s.md.json models ../../tmp/s44/$c --candidate-table /tmp/s44/p29_$s.md.json --methods fuser
  done
  echo "== $s e_p29 vs p28"; /usr/bin/python3 heldout_paired.py /tmp/s43/p28_$s.md.json ../../tmp/s43/e_p28 ../../tmp/s44/e_p29 --candidate-table /tmp/s44/p29_$s.md.json --methods fuser
done > /tmp/s44/paired.txt 2>&1
echo done > /tmp/s44/evalp29.done
