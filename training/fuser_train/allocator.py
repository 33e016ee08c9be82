"""Give freed memory back to the kernel in data workers when jemalloc keeps it (cpu_env.sh).

cpu_env.sh preloads jemalloc with freed memory kept (dirty_decay_ms:-1): the trainer re-uses
the same large buffers every step and page faults cost ~0.3 s per 100 MB on this VM. A data
worker that runs a network (the surrogate's frozen prior) allocates ever-changing sizes instead,
and with nothing returned it grew by ~2 GB a minute (15 GB, then OOM-killed). The trainer's
--worker-decay-ms sets a finite decay in the workers through jemalloc's mallctl (without jemalloc
this is a no-op). Measured (session 12, surrogate training, one thread + one worker): decay 1000
ms kept the worker at 0.7 GB, but steps took 12-13 s against ~5 s, so it is not the default.

A periodic purge bounds the growth at a small cost instead (purge_every): every few minutes all
freed pages go back to the kernel at once (0.1 s for 1.2 GB here), and the next step faults its
buffers in once, where a finite decay makes every step fault part of them (session 14: a 20 s
decay made prior steps ~6x slower).
"""
import contextlib
import ctypes
import threading


def _mallctl():
    try:
        f = ctypes.CDLL(None).mallctl
    except (AttributeError, OSError):
        return None
    f.argtypes = [ctypes.c_char_p, ctypes.c_void_p, ctypes.POINTER(ctypes.c_size_t), ctypes.c_void_p, ctypes.c_size_t]
    f.restype = ctypes.c_int
    return f


def _write(mallctl, name: str, value) -> bool:
    return mallctl(name.encode(), None, None, ctypes.byref(value), ctypes.sizeof(value)) == 0


def set_decay_ms(ms: int) -> bool:
    """Dirty and muzzy decay of every jemalloc arena (existing and new) to ``ms``; False when
    the process is not running on jemalloc."""
    mallctl = _mallctl()
    if mallctl is None:
        return False
    value = ctypes.c_ssize_t(ms)
    ok = all([_write(mallctl, f"arenas.{kind}_decay_ms", value) for kind in ("dirty", "muzzy")])
    count = ctypes.c_uint(0)
    size = ctypes.c_size_t(ctypes.sizeof(count))
    if mallctl(b"arenas.narenas", ctypes.byref(count), ctypes.byref(size), None, 0) != 0:
        return False
    for i in range(count.value):
        for kind in ("dirty", "muzzy"):  # arenas not initialised yet refuse (EFAULT); new ones get the default above
            _write(mallctl, f"arena.{i}.{kind}_decay_ms", value)
    return ok


def purge() -> bool:
    """Give the freed pages of every jemalloc arena back to the kernel now (arena.<all>.purge);
    False when the process is not running on jemalloc."""
    mallctl = _mallctl()
    return mallctl is not None and mallctl(b"arena.4096.purge", None, None, None, 0) == 0  # 4096: all arenas


class _Purger(threading.Thread):
    def __init__(self, seconds):
        super().__init__(name="jemalloc-purge", daemon=True)
        self.seconds, self.purges, self._stop_event = seconds, 0, threading.Event()

    def run(self):
        while not self._stop_event.wait(self.seconds):
            self.purges += purge()

    def stop(self):
        self._stop_event.set()


def purge_every(seconds: float):
    """Starts a daemon thread that purges every `seconds` (see purge); returns it (.stop() ends
    it, .purges counts), or None when seconds <= 0 or the process is not running on jemalloc."""
    if not seconds > 0 or _mallctl() is None:
        return None
    t = _Purger(seconds)
    t.start()
    return t


@contextlib.contextmanager
def purging(seconds: float):
    """purge_every(seconds) for the duration of a with block."""
    t = purge_every(seconds)
    try:
        yield t
    finally:
        if t is not None:
            t.stop()


def decay_ms() -> int:
    """jemalloc's dirty decay of arena 0 (-1 = kept forever); None without jemalloc."""
    mallctl = _mallctl()
    if mallctl is None:
        return None
    value = ctypes.c_ssize_t(0)
    size = ctypes.c_size_t(ctypes.sizeof(value))
    return value.value if mallctl(b"arena.0.dirty_decay_ms", ctypes.byref(value), ctypes.byref(size), None, 0) == 0 else None
