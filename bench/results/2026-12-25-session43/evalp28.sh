# Session 43: p28 (p16 + one 95-minute bf16 run) against the shipped prior v5, alone and in means.
while [ ! -f /tmp/s43/p28.done ]; do sleep 10; done
while ! grep -q "^rc 0" /tmp/build.log; do sleep 10; done
cd /work/main
mkdir -p /tmp/s43/e_p28 /tmp/s43/e_soup6 /tmp/s43/e_soup2
cp /tmp/s43/p28_prior_f16.safetensors /tmp/s43/e_p28/fuser_small_prior.safetensors
V=models/fuser_small_prior.safetensors P=/tmp/s43/p28_prior_f16.safetensors
PYTHONPATH=training /usr/bin/python3 -m fuser_train.average --f16 --out /tmp/s43/e_soup6/fuser_small_prior.safetensors $V $V $V $V $V $P
PYTHONPATH=training /usr/bin/python3 -m fuser_train.average --f16 --out /tmp/s43/e_soup2/fuser_small_prior.safetensors $V $P
M=models,/tmp/s43/e_p28,/tmp/s43/e_soup6,/tmp/s43/e_soup2
H="/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser --threads 2 --models $M"
$H --seeds 900000200-900000229 --out /tmp/s43/p28_200.md > /tmp/s43/p28_200.log 2>&1
$H --seeds 900000300-900000329 --out /tmp/s43/p28_300.md > /tmp/s43/p28_300.log 2>&1
$H --seeds 900000400-900000429 --scans 6 --synth-args "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20" --out /tmp/s43/p28_400.md > /tmp/s43/p28_400.log 2>&1
echo done > /tmp/s43/evalp28.done
