# training/checkpoints/p29_prior_f16.safetensors is in the history at 440ba52 (git show 440ba52:training/checkpoints/p29_prior_f16.safetensors > FILE)
# after the CI check: wait for it
while ! grep -q "^rc " /tmp/s44/ci.log; do sleep 10; done
cd /work/main
eval "$(training/cpu_env.sh 2)"
MIX='[{"weight":0.45},{"mode":"video","adjacent_overlap":[0.8,0.97],"weight":0.1},{"mode":"scan","frame_gap":[0.1,0.5],"weight":0.2},{"mode":"scan","frame_gap":[0.3,2.0],"weight":0.25}]'
PYTHONPATH=training /usr/bin/python3 -m fuser_train.train --config small --run training/runs/p30 \
  --init-weights training/checkpoints/p29_prior_f16.safetensors --seed 65 --minutes 30 --anneal-in-budget --lr 1.5e-4 \
  --warmup 50 --threads 2 --batch 4 --min-scans 2 --max-scans 8 --no-aug --pool 512 --pool-refresh 1 --workers 1 \
  --match-weight 0.5 --trans-weight 0.5 --snapshots --bf16 --ckpt-minutes 5 --synth-settings "$MIX" > /tmp/s44/p30.log 2>&1
PYTHONPATH=training /usr/bin/python3 -m fuser_train.export --ckpt training/runs/p30/ckpt.pt --out /tmp/s44/p30_prior_f16.safetensors --f16 >> /tmp/s44/p30.log 2>&1
echo done > /tmp/s44/p30.done
