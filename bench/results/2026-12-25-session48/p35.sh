# Prepared in session 48: p35 = INIT (a prior, F16 safetensors) + MINUTES (default 90) on the mix lineage_cluttered
# (lineage_near with half of its sequences in rooms with leaning and strewn surfaces, synth --tilt 1), the p33/p34
# recipe with a new seed. Then plain FUSER on the held-out sets rooms, fresh, fragments, near and cluttered against
# INIT and v6: a gain on `cluttered` and the real sets beyond `rooms` is the clutter's.
# Cut off? On the same machine `MINUTES=<minutes left> bash p35.sh` resumes training/runs/p35; on a fresh one it
# starts anew from INIT.
mkdir -p /tmp/s49
cd /work/main
eval "$(training/cpu_env.sh 2)"
if [ -f training/runs/p35/ckpt.pt ]; then start="--resume"; else start="--init-weights ${INIT:?set INIT to the prior to start from}"; fi
PYTHONPATH=training /usr/bin/python3 -m fuser_train.train --config small --run training/runs/p35 $start \
  --seed 71 --minutes "${MINUTES:-90}" --anneal-in-budget --lr 1.5e-4 \
  --warmup 50 --threads 2 --batch 4 --min-scans 2 --max-scans 8 --no-aug --pool 512 --pool-refresh 1 --workers 1 \
  --match-weight 0.5 --trans-weight 0.5 --snapshots --bf16 --ckpt-minutes 5 --synth-settings lineage_cluttered >> /tmp/s49/p35.log 2>&1
PYTHONPATH=training /usr/bin/python3 -m fuser_train.export --ckpt training/runs/p35/ckpt.pt --out /tmp/s49/p35_prior_f16.safetensors --f16 >> /tmp/s49/p35.log 2>&1
echo done > /tmp/s49/p35.done
