#!/bin/bash
# Session 39: fuser+icp with the final code (/tmp/bin_sync) on the long sequences cache_compare.sh generated
# under /tmp/cc, against its "new" (cache-only) poses.
for d in /tmp/cc/L9000000{60,61,62,63,65} /tmp/cc/L90000046{1,2}; do
  o=$d/sync
  /usr/bin/time -f "%e %U" -o $o.time /tmp/bin_sync/fuser_align --method fuser+icp --threads 2 --quiet --out $o.txt $d/data > $o.log 2>&1
  rr=$(/tmp/bin_sync/fuser_eval --data $d/data --pred $o.txt | grep -m1 'RR % (RE' | awk '{print $(NF-1)}')
  cmp -s $d/new.txt $o.txt && same=identical || same=DIFFERENT
  echo "$(basename $d) cache $(cat $d/new.time) | cache+sync RR $rr $(cat $o.time) | $same"
done
