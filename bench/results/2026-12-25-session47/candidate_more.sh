# Session 47, after candidate_s24.sh: (a) the prior mean(v6, p33) (session 46's soup) with s24, FUSER-DF and plain
# FUSER; (b) the shipped prior with the surrogate mean(v7, s24). Both on the four held-out sets and the real sets.
cd /work/main
mkdir -p /tmp/s47/soupprior; cp /tmp/s46/soup33_prior_f16.safetensors /tmp/s47/soupprior/soup33_prior_f16.safetensors
CANDIDATE_METHODS=identity,fuser,fuser-df bench/candidate.sh /tmp/s47/soupprior/soup33_prior_f16.safetensors \
  /tmp/s47/s24_surrogate_f16.safetensors /tmp/s47/cand_soup_s24 fuser-df held.md > /tmp/s47/cand_soup_s24.log 2>&1
mkdir -p /tmp/s47/v6copy; cp models/fuser_small_prior.safetensors /tmp/s47/v6copy/v6_prior_f16.safetensors
CANDIDATE_METHODS=identity,fuser-df bench/candidate.sh /tmp/s47/v6copy/v6_prior_f16.safetensors \
  /tmp/s47/soup_v7_s24_f16.safetensors /tmp/s47/cand_v7s24 fuser-df held.md > /tmp/s47/cand_v7s24.log 2>&1
echo done > /tmp/s47/cand_more.done
