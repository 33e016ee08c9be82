# Session 48: the shipped v6 + v8 on the new held-out set `cluttered` (rooms with synth --tilt 1) beside `rooms`
# (same generator, tilt 0): plain FUSER and FUSER-DF. A drop from rooms to cluttered says the leaning and
# strewn surfaces are something the model has not learnt.
while [ ! -f /tmp/s48/evalp34.done ]; do sleep 10; done
cd /work/main
/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser,fuser-df --threads 2 \
  --models models,/tmp/s48/e_p34 --set cluttered --out /tmp/s48/cluttered.md > /tmp/s48/cluttered.log 2>&1
echo done > /tmp/s48/cluttered.done
