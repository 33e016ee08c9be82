# Session 45: p31 = p30 (training/checkpoints/p30_prior_f16.safetensors) + 95 minutes on the fresh stream (refresh 1).
cd /work/main
eval "$(training/cpu_env.sh 2)"
MIX='[{"weight":0.45},{"mode":"video","adjacent_overlap":[0.8,0.97],"weight":0.1},{"mode":"scan","frame_gap":[0.1,0.5],"weight":0.2},{"mode":"scan","frame_gap":[0.3,2.0],"weight":0.25}]'
PYTHONPATH=training /usr/bin/python3 -m fuser_train.train --config small --run training/runs/p31 \
  --init-weights training/checkpoints/p30_prior_f16.safetensors --seed 66 --minutes 95 --anneal-in-budget --lr 1.5e-4 \
  --warmup 50 --threads 2 --batch 4 --min-scans 2 --max-scans 8 --no-aug --pool 512 --pool-refresh 1 --workers 1 \
  --match-weight 0.5 --trans-weight 0.5 --snapshots --bf16 --ckpt-minutes 5 --synth-settings "$MIX" > /tmp/s45/p31.log 2>&1
PYTHONPATH=training /usr/bin/python3 -m fuser_train.export --ckpt training/runs/p31/ckpt.pt --out /tmp/s45/p31_prior_f16.safetensors --f16 >> /tmp/s45/p31.log 2>&1
echo done > /tmp/s45/p31.done
