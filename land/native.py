"""C sources compiled once per machine and loaded with ctypes: the planner's rollout kernels
(land/kernels.py) and the simulator's camera (sim2d/render.py).

A build is cached under ~/.cache/land (or $XDG_CACHE_HOME/land), keyed by the source, the compiler,
its flags and the CPU, since it may be compiled for this CPU (-march=native): a home shared by two
kinds of machine keeps one build per kind. Imports nothing of the project, so sim2d may use it.
"""

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path


class BuildError(Exception):
    """No C compiler, or it could not build or load the source: the message says which."""


def cache_dir() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "land"


def _cpu() -> str:
    try:  # the CPU's model and flags: a build for one CPU may not run on another sharing this home
        return "".join(line for line in Path("/proc/cpuinfo").read_text().splitlines()[:30]
                       if line.startswith(("model name", "flags")))
    except OSError:
        return platform.processor()


def compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")


def build(source: Path, common: list[str], tuned: tuple[list[str], ...]) -> tuple[ctypes.CDLL, str]:
    """The shared library of `source` built with `common` flags and the first of `tuned` (tried in
    turn) that compiles, from the cache where it was built before; and the build's key."""
    cc = compiler()
    if cc is None:
        raise BuildError("no C compiler found")
    try:
        version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
        flags = [f for option in tuned for f in option]
        key = "\n".join([source.read_text(), *common, *flags, version, _cpu()])
        key = hashlib.sha256(key.encode()).hexdigest()[:16]
        cache_dir().mkdir(parents=True, exist_ok=True)
        library = cache_dir() / f"{source.stem}-{key}.so"
        if not library.exists() and not _compile(cc, source, common, tuned, library):
            raise BuildError(f"{cc} could not build {source.name}")
        return ctypes.CDLL(str(library)), key
    except OSError as e:
        raise BuildError(f"{source.name} could not be built or loaded ({e})") from e


def _compile(cc: str, source: Path, common: list[str], tuned: tuple[list[str], ...], target: Path) -> bool:
    for option in tuned:
        with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
            out = Path(tmp) / target.name
            if subprocess.run([cc, *common, *option, str(source), "-o", str(out)], capture_output=True).returncode == 0:
                os.replace(out, target)  # atomic: a concurrent build never sees half a library
                return True
    return False
