cd /work/main
eval "$(training/cpu_env.sh 2)"
for mode in bf16 fp32; do
  extra=""; [ $mode = bf16 ] && extra="--bf16"
  rm -rf /tmp/s42/ab_$mode
  PYTHONPATH=training /usr/bin/python3 -m fuser_train.train --config small --run /tmp/s42/ab_$mode \
    --init-weights models/fuser_small_prior.safetensors --steps 150 --minutes 40 --lr 1.5e-4 --warmup 30 --threads 2 --batch 4 \
    --no-aug --pool 32 --pool-refresh 0 --workers 1 --match-weight 0.5 --trans-weight 0.5 --seed 61 --val-every 0 $extra \
    > /tmp/s42/ab_$mode.log 2>&1
done
echo done > /tmp/s42/ab.done
