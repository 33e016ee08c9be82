"""Smoke test of the benchmark driver (bench/run): one tiny synthetic dataset, five methods,
random tiny FUSER weights; checks that the run JSONs, summary.json and REPORT.md are written and
parse. No timing asserts."""
import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("PCL_FUSER_BIN_DIR", ROOT / "build" / "bin"))
NEEDED = ("fuser_align", "fuser_eval", "fuser_random_weights")
needs_tools = pytest.mark.skipif(not all((BIN / t).is_file() for t in NEEDED), reason=f"needs {', '.join(NEEDED)} in {BIN}")


@needs_tools
def test_bench_quick_smoke(tmp_path):
    out = tmp_path / "results"
    no_models = tmp_path / "no_models"  # forces random tiny weights even when trained models are shipped
    no_models.mkdir()
    methods = ["identity", "odometry", "classical-sparse", "fuser", "icp"]
    r = subprocess.run(["/usr/bin/python3", str(ROOT / "bench" / "run"), "--quick", "--datasets", "synth_3",
                        "--methods", ",".join(methods), "--scaling", "none", "--random-config", "tiny",
                        "--models", str(no_models), "--build", str(BIN), "--out", str(out)],
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=300)
    assert r.returncode == 0, r.stdout
    for m in methods:
        rec = json.loads((out / "runs" / f"synth_3__{m}.json").read_text())
        assert rec["status"] == "ok", rec
        assert rec["num_scans"] == 3
        assert rec["metrics"]["all"]["num_pairs"] == 3
        assert len(rec["pairs"]) == 3
        assert rec["metrics_check"]["agree"], rec["metrics_check"]
        assert rec["cpu_s"] >= 0 and rec["peak_rss_mb"] >= 0
        assert "Model name" in rec["machine"] or "os_cpu_count" in rec["machine"]
    fuser = json.loads((out / "runs" / "synth_3__fuser.json").read_text())
    assert fuser["accuracy_valid"] is False and "random tiny" in fuser["model"]
    assert fuser["num_pair_registrations"] == 0
    # icp starts from the odometry baseline's poses (the same deterministic chain) and improves it
    odo, icp = (json.loads((out / "runs" / f"synth_3__{m}.json").read_text()) for m in ("odometry", "icp"))
    assert "--init" in icp["command"] and odo["command"] == "(odometry poses)"
    assert icp["metrics"]["all"]["mean_re_deg"] < odo["metrics"]["all"]["mean_re_deg"]
    summary = json.loads((out / "summary.json").read_text())
    assert [x["method"] for x in summary["runs"]] == methods
    report = (out / "REPORT.md").read_text()
    assert "## synth_3" in report and "| classical-sparse |" in report
    assert "no trained model" in report
    # the identity baseline's numbers in the report come from its run record
    ident = json.loads((out / "runs" / "synth_3__identity.json").read_text())
    assert f"| identity | 0 | {ident['metrics']['all']['rotation_ecdf_deg']['3']:.1f} |" in report


@needs_tools
def test_heldout_compares_model_folders(tmp_path):
    """bench/heldout.py on one 3-scan held-out sequence: the shipped models and a folder of random
    tiny weights, side by side; a folder without a prior is refused by name."""
    rand = tmp_path / "random"
    rand.mkdir()
    subprocess.run([str(BIN / "fuser_random_weights"), "--config", "tiny", "--out",
                    str(rand / "fuser_small_prior.safetensors")], check=True, stdout=subprocess.DEVNULL)
    out = tmp_path / "heldout.md"
    cmd = ["/usr/bin/python3", str(ROOT / "bench" / "heldout.py"), "--build", str(BIN), "--seeds", "900000200",
           "--scans", "3", "--methods", "fuser,fuser+icp", "--work", str(tmp_path / "work"), "--out", str(out)]
    r = subprocess.run(cmd + ["--models", f"{ROOT / 'models'},{rand}"], stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = [l for l in out.read_text().splitlines() if l.startswith("| ") and " | method | " not in l]
    assert [l.split(" | ")[1] for l in rows] == ["identity", "fuser", "fuser+icp", "fuser", "fuser+icp"]
    per_seq = json.loads(Path(str(out) + ".json").read_text())["per_sequence"]
    assert all(len(v) == 1 and 0 <= v[0]["RR"] <= 100 for v in per_seq.values())
    icp = [v[0] for k, v in per_seq.items() if k.endswith("| fuser+icp")]
    assert all(v["pairs"] > 0 for v in icp)
    bad = subprocess.run(cmd + ["--models", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert bad.returncode != 0 and "fuser_small_prior.safetensors" in bad.stderr


@needs_tools
def test_heldout_generator_options_get_their_own_sequences(tmp_path):
    """--synth-args: fused-fragment sequences in a folder of their own (not the cached single-frame
    sequence of the same seed), named in the table's heading; the seed and size stay heldout.py's."""
    out, work = tmp_path / "frag.md", tmp_path / "work"
    cmd = ["/usr/bin/python3", str(ROOT / "bench" / "heldout.py"), "--build", str(BIN), "--seeds", "900000400",
           "--scans", "2", "--methods", "fuser", "--work", str(work), "--models", str(ROOT / "models")]
    frag = "--mode scan --frame-gap 1.0 1.5 --fragment-frames 3 4 --max-points 4000"
    r = subprocess.run(cmd + ["--synth-args", frag, "--out", str(out)], stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert frag in out.read_text().splitlines()[0]
    (folder,) = work.iterdir()
    assert folder.name.startswith("seed900000400_n2_")
    assert "fused into fragments (3-4 frames" in (folder / "SOURCE.md").read_text()
    bad = subprocess.run(cmd + ["--synth-args", "--seed 3"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert bad.returncode != 0 and "--synth-args may not set --seed" in bad.stderr


def test_heldout_named_sets_fix_the_sequences(tmp_path, monkeypatch):
    """--set: the held-out sets of the ship decisions, by name (30 sequences each, no seed in two); mixing a set with its own
    --seeds / --scans / --synth-args is refused by name, an unknown set too."""
    monkeypatch.syspath_prepend(str(ROOT / "bench"))
    import heldout
    assert heldout.SETS["fragments"] == ("900000400-900000429", 6,
                                         "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20")
    assert len(heldout.parse_seeds(heldout.SETS["rooms"][0])) == 30
    seeds = [set(heldout.parse_seeds(v[0])) for v in heldout.SETS.values()]
    assert all(len(a) == 30 for a in seeds) and len(set().union(*seeds)) == 30 * len(seeds)  # disjoint sets
    cmd = ["/usr/bin/python3", str(ROOT / "bench" / "heldout.py"), "--build", str(BIN), "--work", str(tmp_path)]
    for extra, says in ((["--set", "fragments", "--scans", "3"], "--set fragments fixes the sequences; drop --scans"),
                        (["--set", "rooms", "--seeds", "1"], "drop --seeds"),
                        (["--set", "kitchens"], "invalid choice: 'kitchens'")):
        r = subprocess.run(cmd + extra, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert r.returncode != 0 and says in r.stderr, r.stderr
    assert not list(tmp_path.iterdir())


@needs_tools
def test_heldout_align_args_reach_every_run(tmp_path):
    """--align-args: passed to fuser_align (an out-of-range step count fails there, by name), named
    in the table's heading; options heldout.py sets itself are refused."""
    out = tmp_path / "steps.md"
    cmd = ["/usr/bin/python3", str(ROOT / "bench" / "heldout.py"), "--build", str(BIN), "--seeds", "900000200",
           "--scans", "2", "--methods", "fuser-df", "--work", str(tmp_path / "work"), "--models", str(ROOT / "models")]
    r = subprocess.run(cmd + ["--align-args", "--steps 2", "--out", str(out)], stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert out.read_text().splitlines()[0].endswith("--threads 1 --steps 2.")
    bad = subprocess.run(cmd + ["--align-args", "--steps 0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert bad.returncode != 0 and "diffusion steps must be in 1..1000, got 0" in bad.stderr
    taken = subprocess.run(cmd + ["--align-args", "--model x.safetensors"], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    assert taken.returncode != 0 and "--align-args may not set" in taken.stderr


def test_icp_gaps_leaves_every_fourth_pose_out(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "bench"))
    monkeypatch.syspath_prepend(str(ROOT / "training"))
    from benchlib import methods
    data = tmp_path / "seq"
    data.mkdir()
    names = [f"scan_{k:03d}" for k in range(9)]
    with open(data / "poses.txt", "w") as f:
        for k, n in enumerate(names):
            (data / f"{n}.ply").write_text("")  # only the names are read
            f.write(n + " " + " ".join(map(str, [1, 0, 0, 0.1 * k, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1])) + "\n")
    ctx = {"bin_dir": str(BIN), "threads": 1}
    for method, kept in (("icp", names), ("icp-gaps", [n for k, n in enumerate(names) if k not in (3, 7)])):
        pred = str(tmp_path / f"{method}.txt")
        cmd = methods.command(method, str(data), pred, ctx)
        assert cmd[cmd.index("--method") + 1] == "icp"
        init = cmd[cmd.index("--init") + 1]
        assert [line.split()[0] for line in open(init)] == kept


def test_heldout_paired_differences_and_refusals(tmp_path):
    """bench/heldout_paired.py: the paired mean and counts from hand-made per-sequence rows, the
    candidate row from a second table, two sets pooled, and refusals naming a missing row, different
    seeds, unequal table lists or an unreadable table."""
    def table(path, seeds, rows):
        path.write_text(json.dumps({"seeds": seeds, "scans": 8, "per_sequence": rows}))
        return str(path)

    def seq(rr):
        return [{"RR": v, "RE<3": v, "TE<0.05": 0.0} for v in rr]

    a = table(tmp_path / "a.json", [1, 2, 3], {"models | fuser": seq([10, 20, 30]), "cand | fuser": seq([20, 20, 60])})
    b = table(tmp_path / "b.json", [1, 2, 3], {"cand | fuser": seq([0, 20, 30])})
    c = table(tmp_path / "c.json", [4, 5, 6], {"cand | fuser": seq([0, 20, 30])})
    script = ["/usr/bin/python3", str(ROOT / "bench" / "heldout_paired.py")]

    def run(*args):
        return subprocess.run(script + list(args) + ["--methods", "fuser"], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)

    def rr_cells(r):  # mean, std. error, better, worse, same of the RR row
        assert r.returncode == 0, r.stderr
        return [l for l in r.stdout.splitlines() if l.startswith("| fuser | RR |")][0].split(" | ")[2:7]
    assert rr_cells(run(a, "models", "cand")) == ["+13.3", "8.8", "2", "0", "1 |"]  # differences 10, 0, 30
    assert rr_cells(run(a, "models", "cand", "--candidate-table", b)) == ["-3.3", "3.3", "0", "1", "2 |"]
    missing = run(a, "models", "other")
    assert missing.returncode != 0 and "other | fuser" in missing.stderr
    other_seeds = run(a, "models", "cand", "--candidate-table", c)
    assert other_seeds.returncode != 0 and "seeds" in other_seeds.stderr
    # two sets pooled: differences 10, 0, 30 and -10, 0, 0 over six sequences
    pooled = run(f"{a},{a}", "models", "cand", "--candidate-table", f"{a},{b}")
    assert pooled.returncode == 0, pooled.stderr
    assert "== pooled over 6 sequences of 2 tables" in pooled.stdout
    assert rr_cells(pooled) == ["+13.3", "8.8", "2", "0", "1 |"]  # the first set's table comes first
    last_rr = [l for l in pooled.stdout.splitlines() if l.startswith("| fuser | RR |")][-1]
    assert last_rr.split(" | ")[2:7] == ["+5.0", "5.6", "2", "1", "3 |"]
    unequal = run(f"{a},{a}", "models", "cand", "--candidate-table", b)
    assert unequal.returncode != 0 and "2 tables but 1 candidate tables" in unequal.stderr
    absent = run(f"{a},{tmp_path / 'none.json'}", "models", "cand")
    assert absent.returncode != 0 and "cannot read the table" in absent.stderr and "none.json" in absent.stderr


def test_synthetic_dataset_variants(tmp_path, monkeypatch):
    """bench/run's synth_<N> / synthvideo_<N> / synthfrag_<N>: each its own seed and generator options."""
    monkeypatch.syspath_prepend(str(ROOT / "bench"))
    from benchlib import datasets
    made = {name: datasets.prepare(name, str(tmp_path / "none"), str(tmp_path), str(ROOT))
            for name in ("synthvideo_2", "synthfrag_2")}
    assert made["synthfrag_2"].note.startswith("fuser_train.synth --seed 904000002 --scans 2 --mode scan")
    source = (Path(made["synthfrag_2"].path) / "SOURCE.md").read_text()
    assert "fused into fragments (8-20 frames" in source
    assert "--mode video" in made["synthvideo_2"].note and "fragment" not in made["synthvideo_2"].note
    with pytest.raises(ValueError, match="synthfrag_<N>"):
        datasets.prepare("synthfragment_2", str(tmp_path / "none"), str(tmp_path), str(ROOT))


def test_scan_stats_tells_boxes_from_curves(tmp_path, monkeypatch):
    """bench/scan_stats.py: two walls meeting at a right angle are planar, thin and all Manhattan;
    a sphere is neither; overlap at the poses is 1 for a copy and 0 far away; a row per set from
    the command line, and a pattern that matches nothing is refused by name."""
    monkeypatch.syspath_prepend(str(ROOT / "bench"))
    monkeypatch.syspath_prepend(str(ROOT / "training"))
    import numpy as np
    import scan_stats
    from fuser_train.data import Sequence, save_folder
    rng = np.random.default_rng(0)
    g = np.arange(0.0, 2.0, 0.005)
    a, b = np.meshgrid(g, g)
    walls = np.concatenate([np.stack([a.ravel(), np.zeros(a.size), b.ravel()], 1),
                            np.stack([np.zeros(a.size), a.ravel(), b.ravel()], 1)])
    walls += rng.normal(0, 0.002, walls.shape)
    box = scan_stats.scan_row(walls)
    assert box["planar"] > 0.9 and box["manhattan"] > 0.95 and 0.2 < box["thick"] < 1.0, box  # 2 mm / sqrt(16)
    d = rng.normal(size=(200000, 3))
    sphere = scan_stats.scan_row(0.5 * d / np.linalg.norm(d, axis=1, keepdims=True))
    assert sphere["manhattan"] < 0.5, sphere
    far = np.eye(4)
    far[0, 3] = 10.0
    assert scan_stats.pair_overlaps([walls, walls, walls], [np.eye(4), np.eye(4), far]) == [1, 0, 1, 0, 0, 0]
    seq = Sequence([walls.astype(np.float32)] * 2, np.stack([np.eye(4)] * 2))
    save_folder(seq, tmp_path / "walls", "two walls\n")
    cmd = ["/usr/bin/python3", str(ROOT / "bench" / "scan_stats.py")]
    r = subprocess.run(cmd + [f"walls={tmp_path / 'wal*'}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert r.returncode == 0, r.stderr
    row = r.stdout.splitlines()[-1].split(" | ")
    assert row[0] == "| walls" and row[1:3] == ["1", "2"] and row[-1] == "1.00 |", row
    bad = subprocess.run(cmd + [f"none={tmp_path / 'nothing*'}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert bad.returncode != 0 and "none: no data folder matches" in bad.stderr
