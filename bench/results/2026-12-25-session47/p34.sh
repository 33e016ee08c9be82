# Prepared in session 47 for the next one: p34 = p33 (training/checkpoints/p33_prior_f16.safetensors, the lineage
# head: v6 + 90 min) + 90 minutes on the mix lineage_near (30% of the lineage's sequences with a 2.5-3.5 m sensor,
# as the real RGB-D sets are; bench/scan_stats.py), session 46's p33 recipe with a new seed. Then plain FUSER on the
# four held-out sets (bench/heldout.py --set rooms|fresh|fragments|near) against v6 and p33: a gain on `near` well
# beyond the one on `rooms` is the short-range data's, not the steps'.
# Cut off? On the same machine `MINUTES=<minutes left> bash p34.sh` resumes training/runs/p34 (the learning rate annealing
# over the whole time); on a fresh one it starts anew.
mkdir -p /tmp/s48
cd /work/main
eval "$(training/cpu_env.sh 2)"
if [ -f training/runs/p34/ckpt.pt ]; then start="--resume"; else start="--init-weights training/checkpoints/p33_prior_f16.safetensors"; fi
PYTHONPATH=training /usr/bin/python3 -m fuser_train.train --config small --run training/runs/p34 $start \
  --seed 70 --minutes "${MINUTES:-90}" --anneal-in-budget --lr 1.5e-4 \
  --warmup 50 --threads 2 --batch 4 --min-scans 2 --max-scans 8 --no-aug --pool 512 --pool-refresh 1 --workers 1 \
  --match-weight 0.5 --trans-weight 0.5 --snapshots --bf16 --ckpt-minutes 5 --synth-settings lineage_near >> /tmp/s48/p34.log 2>&1
PYTHONPATH=training /usr/bin/python3 -m fuser_train.export --ckpt training/runs/p34/ckpt.pt --out /tmp/s48/p34_prior_f16.safetensors --f16 >> /tmp/s48/p34.log 2>&1
echo done > /tmp/s48/p34.done
