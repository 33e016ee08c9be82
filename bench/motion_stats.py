#!/usr/bin/env python3
"""Frame-to-frame camera motion of real sequences and of the synthetic generator's modes.

    /usr/bin/python3 bench/motion_stats.py --data ../shared/data/3dmatch_toolbox_rgbd_clip10 \
        --raw ../shared/data/3dmatch_toolbox_rgbd_clip10/raw \
        --synthetic 900000300-900000307 --scans 10 \
        --synth-settings '[{"mode": "video", "adjacent_overlap": [0.8, 0.97]}, {"mode": "scan", "frame_gap": [0.1, 0.3]}]'

One markdown row per set: median translation (cm) and rotation (deg) between consecutive scans,
and centimetres per degree (total translation over total rotation): hand-held RGB-D scanning
moves a few cm per degree; a camera that turns in place, well under one.
"""
import argparse
import glob
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "training"))
from fuser_train.data import read_matrix_txt, read_poses_txt  # noqa: E402
from fuser_train.evaluate import parse_seeds  # noqa: E402
from fuser_train.synth import generate_sequence  # noqa: E402
from fuser_train.trajectory import adjacent_motion  # noqa: E402


def _row(name, sequences, motions):
    m = np.concatenate(motions)
    ratio = 100.0 * m[:, 0].sum() / max(m[:, 1].sum(), 1e-9)
    return (f"| {name} | {sequences} | {len(m)} | {100 * np.median(m[:, 0]):.2f} | {np.median(m[:, 1]):.2f} "
            f"| {ratio:.2f} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", action="append", default=[], help="folder with poses.txt (repeatable)")
    ap.add_argument("--raw", action="append", default=[],
                    help="folder of 3DMatch-style *.pose.txt frames, taken in name order (repeatable)")
    ap.add_argument("--synthetic", help='seeds "A-B" or "a,b,c"')
    ap.add_argument("--scans", type=int, default=10)
    ap.add_argument("--synth-settings", default="[{}]", help="JSON settings object or list; one row each")
    args = ap.parse_args(argv)
    print("| set | sequences | pairs | median cm | median deg | cm per deg |")
    print("|---|---|---|---|---|---|")
    for folder in args.data:
        _, poses = read_poses_txt(os.path.join(folder, "poses.txt"))
        print(_row(os.path.basename(os.path.normpath(folder)), 1, [adjacent_motion(poses)]))
    for folder in args.raw:
        files = sorted(glob.glob(os.path.join(folder, "*.pose.txt")))
        if len(files) < 2:
            ap.error(f"{folder}: fewer than two *.pose.txt files")
        poses = np.stack([read_matrix_txt(f, (4, 4)) for f in files])
        print(_row(f"{os.path.basename(os.path.normpath(os.path.dirname(folder + '/')))} ({len(files)} frames)", 1,
                   [adjacent_motion(poses)]))
    if args.synthetic:
        parsed = json.loads(args.synth_settings)
        for settings in (parsed if isinstance(parsed, list) else [parsed]):
            seeds = parse_seeds(args.synthetic)
            motions = [adjacent_motion(generate_sequence(s, args.scans, **settings).poses) for s in seeds]
            print(_row(f"synthetic {json.dumps(settings) if settings else 'default'}", len(seeds), motions))


if __name__ == "__main__":
    main()
