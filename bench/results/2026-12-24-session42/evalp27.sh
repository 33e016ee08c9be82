while [ ! -f /tmp/s42/p27.done ]; do sleep 10; done
cd /work/main
mkdir -p /tmp/s42/e_p27 /tmp/s42/e_soup6
cp /tmp/s42/p27_prior_f16.safetensors /tmp/s42/e_p27/fuser_small_prior.safetensors
V=models/fuser_small_prior.safetensors
PYTHONPATH=training /usr/bin/python3 -m fuser_train.average --f16 --out /tmp/s42/e_soup6/fuser_small_prior.safetensors $V $V $V $V $V /tmp/s42/p27_prior_f16.safetensors
M=models,/tmp/s42/e_p27,/tmp/s42/e_soup6
/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser --threads 2 --models $M --seeds 900000200-900000229 --out /tmp/s42/p27_200.md > /tmp/s42/p27_200.log 2>&1
/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser --threads 2 --models $M --seeds 900000300-900000329 --out /tmp/s42/p27_300.md > /tmp/s42/p27_300.log 2>&1
/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser --threads 2 --models $M --seeds 900000400-900000429 --scans 6 --synth-args "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20" --out /tmp/s42/p27_400.md > /tmp/s42/p27_400.log 2>&1
echo done > /tmp/s42/evalp27.done
