"""Every fenced block of README.md is run by a test. The blocks are read from README.md at test
time, so editing a snippet into something that no longer works fails here.

- Quick start (bash): not run (scripts/test.sh runs this suite, and .ci/run runs scripts/test.sh,
  so CI exercises the block itself); each line must be `bash <script>` naming a script that exists
  and parses (`bash -n`), and .ci/run must call scripts/test.sh.
- Command line, plain synopsis: every option it lists is in `fuser_align --help`, and back.
- Command line (bash): run as written, in a sandbox (below); exit 0, poses.g2o and merged.ply
  written, fuser_eval prints its table.
- C++ (PCL): compiled and run by the ctest entry readme_cpp_snippet (tests/CMakeLists.txt,
  tests/readme/test_readme_cpp.cpp.in); here only checked to be the one ```cpp block.
- Python: exec'd with cwd = the repository root, then its `result` is checked.
- Train your own (bash): run in the sandbox with two substitutions: TRAIN_BUDGET is appended to
  the `fuser_train.train` line (argparse keeps the last occurrence, so it overrides --config and
  --minutes: a 2-step tiny model instead of an hour of `small`), and the literal `...` of the
  `fuser_align` line becomes the bundled sample folder `examples/data/synthetic_room`.

The sandbox is a temporary directory laid out like the checkout's neighbourhood so the snippets'
relative paths resolve and their writes stay in it: tmp/repo/build -> the real build directory
(PCL_FUSER_BIN_DIR/..), tmp/repo/examples -> the real examples/, tmp/repo/models (a real folder of
links to the shipped model files), tmp/repo/training (a real folder with fuser_train -> the real
package, so training/runs lands in tmp), tmp/shared/data -> the real shared data. cwd tmp/repo.
"""
import os
import re
import shlex
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
README = REPO / "README.md"
BIN = Path(os.environ.get("PCL_FUSER_BIN_DIR", REPO / "build" / "bin"))
BUILD = BIN.parent
DATA = Path(os.environ.get("PCL_FUSER_SHARED_DATA", REPO.parent / "shared" / "data"))
SAMPLE = "examples/data/synthetic_room"

TRAIN_BUDGET = ("--config tiny --minutes 0.5 --steps 2 --threads 1 --workers 0 --batch 1 --max-scans 3 "
                "--pool 0 --val-every 0 --val-seeds 0 --data-dir ''")

needs_tools = pytest.mark.skipif(not (BIN / "fuser_align").exists() or not (BIN / "fuser_eval").exists(),
                                 reason=f"fuser_align / fuser_eval not built in {BIN}")


@dataclass
class Block:
    section: str  # the "## " heading above the block
    lang: str     # the fence's info string ("" for a plain block)
    code: str
    line: int     # line of the opening fence in README.md


def readme_blocks():
    text = README.read_text()
    blocks = []
    for m in re.finditer(r"^```(\S*)\n(.*?)^```[ \t]*$", text, re.M | re.S):
        headings = re.findall(r"^## (.+)$", text[:m.start()], re.M)
        blocks.append(Block(headings[-1] if headings else "", m.group(1), m.group(2),
                            text.count("\n", 0, m.start()) + 1))
    return blocks


# (section prefix, fence language) of every block a test here or the readme_cpp_snippet ctest covers.
COVERED = [("Quick start", "bash"), ("Command line", ""), ("Command line", "bash"), ("C++", "cpp"),
           ("Python", "python"), ("Train your own", "bash")]


def readme_block(section, lang):
    found = [b for b in readme_blocks() if b.section.startswith(section) and b.lang == lang]
    assert len(found) == 1, (f"README.md: expected one ```{lang} block under '## {section}...', found "
                             f"{len(found)}; tests/python/test_readme_snippets.py runs it")
    return found[0]


def code_lines(block):
    """The block's commands, backslash continuations joined, blank lines dropped."""
    return [l for l in block.code.replace("\\\n", " ").splitlines() if l.strip()]


@pytest.fixture
def sandbox(tmp_path):
    repo = tmp_path / "repo"
    repo.mkdir()
    (repo / "build").symlink_to(BUILD, target_is_directory=True)
    (repo / "examples").symlink_to(REPO / "examples", target_is_directory=True)
    (repo / "models").mkdir()
    for f in (REPO / "models").iterdir():
        (repo / "models" / f.name).symlink_to(f)
    (repo / "training").mkdir()
    (repo / "training" / "fuser_train").symlink_to(REPO / "training" / "fuser_train", target_is_directory=True)
    (tmp_path / "shared").mkdir()
    (tmp_path / "shared" / "data").symlink_to(DATA, target_is_directory=True)
    return repo


def run_bash(code, cwd, timeout=600):
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")  # no __pycache__ through the fuser_train link
    proc = subprocess.run(["bash", "-e", "-u", "-o", "pipefail", "-c", code], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"exit {proc.returncode}\n--- script\n{code}\n--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}"
    return proc.stdout + proc.stderr


def test_every_block_is_covered():
    blocks = readme_blocks()
    assert len(blocks) >= len(COVERED)
    for b in blocks:
        assert any(b.section.startswith(s) and b.lang == l for s, l in COVERED), \
            f"README.md line {b.line}: ```{b.lang} block under '## {b.section}' is run by no test"
    for section, lang in COVERED:
        readme_block(section, lang)
    assert sum(b.lang == "cpp" for b in blocks) == 1  # tests/CMakeLists.txt compiles exactly one


def test_quick_start_scripts():
    lines = code_lines(readme_block("Quick start", "bash"))
    assert lines
    for line in lines:
        cmd = shlex.split(line, comments=True)
        assert len(cmd) == 2 and cmd[0] == "bash", f"README quick start: not `bash <script>`: {line!r}"
        script = REPO / cmd[1]
        assert script.is_file(), f"README quick start names {cmd[1]}, which does not exist"
        proc = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
        assert proc.returncode == 0, f"{cmd[1]} does not parse: {proc.stderr}"
    assert "scripts/test.sh" in {shlex.split(l, comments=True)[1] for l in lines}
    ci = REPO / ".ci" / "run"
    assert ci.is_file() and os.access(ci, os.X_OK), ".ci/run missing or not executable"
    ci_cmds = [shlex.split(l, comments=True) for l in ci.read_text().splitlines()]
    assert ["bash", "scripts/test.sh"] in ci_cmds, ".ci/run does not run scripts/test.sh"


@needs_tools
def test_command_line_synopsis_matches_help():
    synopsis = readme_block("Command line", "").code
    assert synopsis.startswith("fuser_align ")
    listed = set(re.findall(r"\[(--[a-z][a-z-]*)\b", synopsis))
    assert len(listed) >= 10, synopsis
    proc = subprocess.run([str(BIN / "fuser_align"), "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    in_help = set(re.findall(r"^\s*(?:-\w, )?(--[a-z][a-z-]*)", proc.stdout, re.M)) - {"--help"}
    assert listed - in_help == set(), f"README lists options fuser_align --help lacks: {sorted(listed - in_help)}"
    assert in_help - listed == set(), f"fuser_align --help has options the README omits: {sorted(in_help - listed)}"


@needs_tools
@pytest.mark.slow  # ~25 s: classical-full on 10 real scans
def test_command_line_example(sandbox):
    clip = DATA / "3dmatch_toolbox_rgbd_clip10"
    if not (clip / "poses.txt").exists():
        pytest.skip(f"no data at {clip}")
    out = run_bash(readme_block("Command line", "bash").code, sandbox)
    g2o, merged = sandbox / "poses.g2o", sandbox / "merged.ply"
    assert g2o.is_file() and merged.is_file(), out
    assert sum(l.startswith("VERTEX_SE3:QUAT") for l in g2o.read_text().splitlines()) == 10
    assert merged.read_bytes()[:4] == b"ply\n"
    # fuser_eval's table: the prediction beside the identity baseline, every scan with a pose.
    assert "pred: poses.g2o" in out, out
    assert re.search(r"^\s+prediction\s+identity\s*$", out, re.M), out
    assert re.search(r"^scans \(missing poses\)\s+10 \(0\)", out, re.M), out
    assert re.search(r"^RR % \(RE<15deg, TE<0\.30m\)\s+\d+\.\d\s+\d+\.\d", out, re.M), out


@pytest.mark.slow  # ~20 s: fuser+icp on the 8 sample scans
def test_python_snippet(monkeypatch):
    pcl_fuser = pytest.importorskip("pcl_fuser", reason="pcl_fuser module not built (build*/python)")
    block = readme_block("Python", "python")
    monkeypatch.chdir(REPO)
    ns = {}
    # Padded so a traceback points at the README line.
    exec(compile("\n" * block.line + block.code, str(README), "exec"), ns)
    assert ns["names"] == [f"scan_{k:03d}" for k in range(8)]
    assert all(c.ndim == 2 and c.shape[1] == 3 and len(c) > 1000 for c in ns["clouds"])
    poses = ns["result"].poses
    assert poses.shape == (8, 4, 4) and poses.dtype == np.float64
    assert np.isfinite(poses).all()
    np.testing.assert_allclose(poses[0], np.eye(4), atol=1e-9)  # "scan i -> frame of scan 0"
    edges = ns["result"].edges
    assert edges
    for e in edges:
        assert e.T_ij.shape == (4, 4) and e.information.shape == (6, 6)
        assert np.isfinite(e.T_ij).all() and np.isfinite(e.information).all()
    assert isinstance(ns["reg"], pcl_fuser.Registration)


@needs_tools
def test_train_your_own(sandbox):
    lines = code_lines(readme_block("Train your own", "bash"))
    train = [i for i, l in enumerate(lines) if "-m fuser_train.train " in l]
    align = [i for i, l in enumerate(lines) if "fuser_align" in l and l.rstrip().endswith(" ...")]
    assert len(train) == 1 and len(align) == 1, f"README 'Train your own' changed shape:\n" + "\n".join(lines)
    lines[train[0]] += " " + TRAIN_BUDGET
    lines[align[0]] = lines[align[0]].rstrip()[:-len("...")] + SAMPLE
    shipped_before = set(os.listdir(REPO / "models"))

    out = run_bash("\n".join(lines), sandbox)

    assert (sandbox / "training" / "runs" / "r1" / "ckpt.pt").is_file(), out
    model = sandbox / "models" / "my_prior.safetensors"
    assert model.is_file() and not model.is_symlink(), out
    assert "config tiny" in out, out  # the appended --config won, as the docstring says
    assert set(os.listdir(REPO / "models")) == shipped_before  # the export stayed in the sandbox
    poses = [l.split() for l in out.splitlines() if re.match(r"scan_\d{3} ", l)]
    assert [p[0] for p in poses] == [f"scan_{k:03d}" for k in range(8)], out
    assert all(len(p) == 17 and np.isfinite(np.array(p[1:], dtype=float)).all() for p in poses), out
