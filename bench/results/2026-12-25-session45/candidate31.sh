# Session 45: p31 with the shipped surrogate (v7) against the shipped pair: fuser+icp and FUSER-DF on the
# three held-out sets, and the real sets (bench/run). Plain FUSER is in p31_{200,300,400}.md.
cd /work/main
HELD_SEEDS=900000200-900000229 FRESH_SEEDS=900000300-900000329 FRAG_SEEDS=900000400-900000429 \
  bench/candidate.sh /tmp/s45/p31_prior_f16.safetensors models/fuser_small_surrogate.safetensors \
  /tmp/s45/cand fuser+icp,fuser-df held_p31.md
