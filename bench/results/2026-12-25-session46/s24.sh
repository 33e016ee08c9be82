# Prepared in session 46 for the next one: s24 = surrogate v7 (models/fuser_small_surrogate.safetensors, trained
# against p15-p17) trained on against the shipped prior v6 on the lineage's mix, 90 minutes on two threads in all.
# Started in session 46's last half hour; a later run resumes training/runs/s24 for the MINUTES left
# (e.g. MINUTES=60), the learning rate annealing over the whole time.
# Then: FUSER-DF on the three held-out sets against v6 + v7, e.g.
#   CANDIDATE_METHODS=identity,fuser-df HELD_SEEDS=900000200-900000229 FRESH_SEEDS=900000300-900000329 \
#   FRAG_SEEDS=900000400-900000429 bench/candidate.sh models/fuser_small_prior.safetensors S24 OUT fuser-df held_s24.md
mkdir -p /tmp/s47
cd /work/main
eval "$(training/cpu_env.sh 2)"
if [ -f training/runs/s24/ckpt.pt ]; then start="--resume"; else start="--init-weights models/fuser_small_surrogate.safetensors"; fi
PYTHONPATH=training /usr/bin/python3 -m fuser_train.train_surrogate --config small --run training/runs/s24 \
  --prior models/fuser_small_prior.safetensors $start \
  --seed 69 --lr 1.5e-4 --warmup 20 --threads 2 --batch 4 --min-scans 2 --max-scans 8 --workers 1 \
  --match-weight 0.5 --trans-weight 1.0 --ckpt-minutes 5 --synth-settings lineage --minutes "${MINUTES:-90}" \
  --anneal-in-budget --bf16 >> /tmp/s47/s24.log 2>&1
PYTHONPATH=training /usr/bin/python3 -m fuser_train.export --ckpt training/runs/s24/ckpt.pt --role surrogate \
  --out /tmp/s47/s24_surrogate_f16.safetensors --f16 >> /tmp/s47/s24.log 2>&1
echo done > /tmp/s47/s24.done
