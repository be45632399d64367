"""The machine line every benchmark prints (shared: the figures mean little without it)."""

import os
import platform
from importlib.metadata import version


def describe(*packages: str, note: str = "") -> str:
    """`machine: <cpu>, <n> cores[ (<note>)], python <v>, <package> <v>, ...; load average <x> (...)`.

    A package that cannot be looked up reads "?" rather than failing the benchmark.
    """
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass

    def v(p):
        try:
            return version(p)
        except Exception:  # PackageNotFoundError, e.g. while the venv is being reinstalled
            return "?"

    load = f"; load average {os.getloadavg()[0]:.2f}" if hasattr(os, "getloadavg") else ""
    libs = ", ".join(f"{p} {v(p)}" for p in packages)
    cores = f"{os.cpu_count()} cores" + (f" ({note})" if note else "")
    return (f"machine: {cpu}, {cores}, python {platform.python_version()}, {libs}{load} "
            f"(other work on a shared machine skews the figures)")
