# Session 45: p31 alone and in means with v5 (and with p29/p30), paired against session 43's v5 rows and session 44's p30 rows.
while [ ! -f /tmp/s45/p31.done ]; do sleep 10; done
cd /work/main
mkdir -p /tmp/s45/e_p31 /tmp/s45/e_soup2
cp /tmp/s45/p31_prior_f16.safetensors /tmp/s45/e_p31/fuser_small_prior.safetensors
PYTHONPATH=training /usr/bin/python3 -m fuser_train.average --f16 --out /tmp/s45/e_soup2/fuser_small_prior.safetensors \
  models/fuser_small_prior.safetensors /tmp/s45/p31_prior_f16.safetensors
H="/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser --threads 2 --models /tmp/s45/e_p31,/tmp/s45/e_soup2"
$H --seeds 900000200-900000229 --out /tmp/s45/p31_200.md > /tmp/s45/p31_200.log 2>&1
$H --seeds 900000300-900000329 --out /tmp/s45/p31_300.md > /tmp/s45/p31_300.log 2>&1
$H --seeds 900000400-900000429 --scans 6 --synth-args "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20" --out /tmp/s45/p31_400.md > /tmp/s45/p31_400.log 2>&1
cd bench
for s in 200 300 400; do
  for c in e_p31 e_soup2; do
    echo "== $s $c vs v5"; /usr/bin/python3 heldout_paired.py /tmp/s43/p28_$s.md.json models ../../tmp/s45/$c --candidate-table /tmp/s45/p31_$s.md.json --methods fuser
  done
  echo "== $s e_p31 vs p30"; /usr/bin/python3 heldout_paired.py /tmp/s44/p30_$s.md.json ../../tmp/s44/e_p30 ../../tmp/s45/e_p31 --candidate-table /tmp/s45/p31_$s.md.json --methods fuser
done > /tmp/s45/paired31.txt 2>&1
echo done > /tmp/s45/evalp31.done
