# Session 46: mean(v6, p33) (the soup: steadier than p33 alone in evalp33.sh) with the shipped surrogate (v7)
# against the shipped pair: fuser+icp and FUSER-DF on the three held-out sets, and the real sets (bench/run). Plain FUSER is in p33_{200,300,400}.md.
cd /work/main
HELD_SEEDS=900000200-900000229 FRESH_SEEDS=900000300-900000329 FRAG_SEEDS=900000400-900000429 \
  bench/candidate.sh /tmp/s46/soup33_prior_f16.safetensors models/fuser_small_surrogate.safetensors \
  /tmp/s46/cand fuser+icp,fuser-df held_soup33.md
