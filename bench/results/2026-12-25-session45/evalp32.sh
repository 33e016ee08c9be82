# Session 45: p32 alone (plain FUSER), paired against v6 (p31) rows of evalp31.sh on the same sequences.
while [ ! -f /tmp/s45/p32.done ]; do sleep 10; done
cd /work/main
mkdir -p /tmp/s45/e_p32
cp /tmp/s45/p32_prior_f16.safetensors /tmp/s45/e_p32/fuser_small_prior.safetensors
H="/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser --threads 2 --models /tmp/s45/e_p32"
$H --seeds 900000200-900000229 --out /tmp/s45/p32_200.md > /tmp/s45/p32_200.log 2>&1
$H --seeds 900000300-900000329 --out /tmp/s45/p32_300.md > /tmp/s45/p32_300.log 2>&1
$H --seeds 900000400-900000429 --scans 6 --synth-args "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20" --out /tmp/s45/p32_400.md > /tmp/s45/p32_400.log 2>&1
cd bench
for s in 200 300 400; do
  echo "== $s e_p32 vs v6 (p31)"; /usr/bin/python3 heldout_paired.py /tmp/s45/p31_$s.md.json ../../tmp/s45/e_p31 ../../tmp/s45/e_p32 --candidate-table /tmp/s45/p32_$s.md.json --methods fuser
done > /tmp/s45/paired32.txt 2>&1
echo done > /tmp/s45/evalp32.done
