# Session 47: surrogate s24 (v7 trained on against prior v6, s24.sh of session 46, 80 min from the start) with the
# shipped prior, against the shipped pair: FUSER-DF on the four held-out sets and the real sets (bench/candidate.sh).
while [ ! -f /tmp/s47/s24.done ]; do sleep 10; done
cd /work/main
CANDIDATE_METHODS=identity,fuser-df bench/candidate.sh models/fuser_small_prior.safetensors \
  /tmp/s47/s24_surrogate_f16.safetensors /tmp/s47/cand_s24 fuser-df held_s24.md > /tmp/s47/cand_s24.log 2>&1
echo done > /tmp/s47/cand_s24.done
