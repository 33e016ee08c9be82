"""allocator.py: jemalloc's decay is set through mallctl when jemalloc is loaded, a no-op otherwise."""
import glob
import os
import subprocess
import sys

import pytest

from fuser_train import allocator

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CHECK = ("from fuser_train import allocator; print(allocator.decay_ms(), allocator.set_decay_ms(1000), "
         "allocator.decay_ms())")


def _jemalloc():
    """The jemalloc library to preload (Debian's, or the one cpu_env.sh fetched); skips without one."""
    libs = (glob.glob("/usr/lib/x86_64-linux-gnu/libjemalloc.so.2")
            + glob.glob(os.path.expanduser("~/.cache/fuser_cpu_env/usr/lib/x86_64-linux-gnu/libjemalloc.so.2")))
    if not libs:
        pytest.skip("no libjemalloc.so.2 here (training/cpu_env.sh fetches one)")
    return libs[0]


def _run(env):
    env = dict(os.environ, PYTHONPATH=os.path.join(REPO, "training"), **env)
    res = subprocess.run([sys.executable, "-c", CHECK], env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    return res.stdout.split()


def test_without_jemalloc_it_is_a_no_op():
    if "jemalloc" in os.environ.get("LD_PRELOAD", ""):
        pytest.skip("this interpreter runs on jemalloc")
    assert allocator.decay_ms() is None
    assert allocator.set_decay_ms(1000) is False


def test_with_jemalloc_the_decay_changes():
    lib = _jemalloc()
    before, ok, after = _run({"LD_PRELOAD": lib, "MALLOC_CONF": "dirty_decay_ms:-1,muzzy_decay_ms:-1"})
    assert (before, ok, after) == ("-1", "True", "1000")


PURGE = ("import torch; from fuser_train import allocator\n"
         "def rss(): return int(open('/proc/self/statm').read().split()[1]) * 4096\n"
         "for k in range(40):\n"
         "    x = torch.empty(int(1e6 * (10 + 7 * k % 53)), dtype=torch.float32).fill_(1.0); del x\n"
         "before = rss(); ok = allocator.purge(); print(ok, before > 2 * rss())\n"
         "t = allocator.purge_every(0.05); import time; time.sleep(0.5); t.stop(); print(t.purges > 0)")


def test_purge_gives_kept_memory_back():
    lib = _jemalloc()
    env = dict(os.environ, PYTHONPATH=os.path.join(REPO, "training"), LD_PRELOAD=lib,
               MALLOC_CONF="dirty_decay_ms:-1,muzzy_decay_ms:-1")
    res = subprocess.run([sys.executable, "-c", PURGE], env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["True", "True", "True"], res.stdout


def test_purge_without_jemalloc_is_a_no_op():
    if "jemalloc" in os.environ.get("LD_PRELOAD", ""):
        pytest.skip("this interpreter runs on jemalloc")
    assert allocator.purge() is False
    assert allocator.purge_every(1.0) is None
