# Session 46: p33 = prior v6 (models/fuser_small_prior.safetensors, p31) + 90 minutes on the fresh stream (refresh 1),
# session 45's p31 recipe with a new seed.
cd /work/main
eval "$(training/cpu_env.sh 2)"
PYTHONPATH=training /usr/bin/python3 -m fuser_train.train --config small --run training/runs/p33 \
  --init-weights models/fuser_small_prior.safetensors --seed 68 --minutes 90 --anneal-in-budget --lr 1.5e-4 \
  --warmup 50 --threads 2 --batch 4 --min-scans 2 --max-scans 8 --no-aug --pool 512 --pool-refresh 1 --workers 1 \
  --match-weight 0.5 --trans-weight 0.5 --snapshots --bf16 --ckpt-minutes 5 --synth-settings lineage > /tmp/s46/p33.log 2>&1
PYTHONPATH=training /usr/bin/python3 -m fuser_train.export --ckpt training/runs/p33/ckpt.pt --out /tmp/s46/p33_prior_f16.safetensors --f16 >> /tmp/s46/p33.log 2>&1
echo done > /tmp/s46/p33.done
