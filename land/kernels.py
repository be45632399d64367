"""The planner's fused C kernels (rollout_kernels.c): compiled once per machine, loaded with ctypes.

The build is cached by land/native.py, keyed by the source, the compiler, its flags and the CPU,
since it is compiled for this CPU (-march=native; $LAND_KERNEL_MARCH names another target, e.g.
haswell for an AVX2-only build). It needs OpenMP, which it then shares with
PyTorch (import torch first: its libgomp.so.1 is the one the library binds to). Where no C compiler
with OpenMP works (Windows, Apple clang), `load()` returns None with one warning and the planner runs
the same arithmetic in PyTorch ops.

Being built does not make the kernels faster on every CPU: the planner times them against its
PyTorch ops once per machine and size (land/rollout.py: choose) and keeps the verdict beside the
build, through `read_choice` / `write_choice`.
"""

import ctypes
import hashlib
import json
import os
import warnings
from functools import cache
from pathlib import Path

import torch  # noqa: F401  (loaded first, so the kernels bind to its libgomp.so.1)

from land import native

SOURCE = Path(__file__).with_name("rollout_kernels.c")
COMMON = ["-O3", "-shared", "-fPIC", "-fopenmp", "-fno-trapping-math"]  # without it, AVX2 gcc leaves the cell scalar
MARCH = os.environ.get("LAND_KERNEL_MARCH", "native")
# Tried in turn: x86 compilers only know the second flag, some others not the first either.
TUNED = ([f"-march={MARCH}", "-mprefer-vector-width=512"], [f"-march={MARCH}"], [])
MAX_WIDTH = 64  # rollout_kernels.c's MAX_EMBEDDING and MAX_MID: the widest layers its kernels take

_P, _L = ctypes.c_void_p, ctypes.c_long
SIGNATURES = {
    "embed_actions": [_P, _L, _P, _L, _L, _L, _L, _P, _P, _P, _P],
    "lstm_step": [_P, _P, _L, _P, _P, _L, _L, _L, _P, _L, _P, _P, _P, _P],
    "lstm_rollout": [_L, _P, _L, _L, _L, _P, _L, _L, _L, _L, _L, _L, _L, _L] + [_P] * 12,
}


def _fallback(why: str) -> None:
    warnings.warn(f"{why}: the planner runs its rollout in PyTorch ops (slower)", stacklevel=3)


@cache
def load() -> ctypes.CDLL | None:
    """The compiled kernels, or None (with one warning) where they cannot be built. `lib.build` is
    the build's key: a hash of the source, the compiler and its flags, and the CPU's model and flags."""
    try:
        lib, key = native.build(SOURCE, COMMON, TUNED)
    except native.BuildError as e:
        return _fallback(f"{e} (with OpenMP)")
    for name, argtypes in SIGNATURES.items():
        getattr(lib, name).argtypes, getattr(lib, name).restype = argtypes, None
    lib.rollout_lanes.argtypes, lib.rollout_lanes.restype = [], ctypes.c_long
    lib.build = key
    return lib


def _choice_path(key: dict) -> Path:
    name = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
    return native.cache_dir() / f"rollout_choice-{key['build']}-{name}.json"


def read_choice(key: dict) -> dict | None:
    """The record `write_choice` kept for this key, or None: none kept, unreadable, or for another key."""
    try:
        record = json.loads(_choice_path(key).read_text())
        return record if record["key"] == key and isinstance(record["fused"], list) else None
    except (OSError, ValueError, KeyError, TypeError):
        return None


def write_choice(key: dict, record: dict) -> Path:
    """Keep {"key": key, **record}, atomically: a concurrent reader sees the old file or the new one."""
    path = _choice_path(key)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps({"key": key, **record}, indent=1))
        os.replace(tmp, path)
    except OSError:  # a read-only cache: measured again next time, which costs a second, not a failure
        tmp.unlink(missing_ok=True)
    return path
