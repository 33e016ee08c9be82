# Session 45 (last 25 minutes): p32 = v6 (models/fuser_small_prior.safetensors, p31) + 25 minutes on the fresh stream (refresh 1), with the preset.
cd /work/main
eval "$(training/cpu_env.sh 2)"
PYTHONPATH=training /usr/bin/python3 -m fuser_train.train --config small --run training/runs/p32 \
  --init-weights models/fuser_small_prior.safetensors --seed 67 --minutes 25 --anneal-in-budget --lr 1.5e-4 \
  --warmup 50 --threads 2 --batch 4 --min-scans 2 --max-scans 8 --no-aug --pool 512 --pool-refresh 1 --workers 1 \
  --match-weight 0.5 --trans-weight 0.5 --snapshots --bf16 --ckpt-minutes 5 --synth-settings lineage > /tmp/s45/p32.log 2>&1
PYTHONPATH=training /usr/bin/python3 -m fuser_train.export --ckpt training/runs/p32/ckpt.pt --out /tmp/s45/p32_prior_f16.safetensors --f16 >> /tmp/s45/p32.log 2>&1
echo done > /tmp/s45/p32.done
