"""The machine line every benchmark prints (shared: the figures mean little without it)."""

import os
import platform
from importlib.metadata import version


# Which core design a (vendor, family, model) is: the kind of these shared machines changes between sessions,
# and "AMD EPYC" alone names both a Zen 3 (AVX2 only) and a Zen 4 (AVX-512).
def kind(info: dict) -> str:
    """'Zen 4, family 25 model 17, AVX-512' from /proc/cpuinfo's first processor."""
    family, model = int(info.get("cpu family", -1)), int(info.get("model", -1))
    flags = info.get("flags", "").split()
    isa = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "no AVX2"
    design = {(25, m): "Zen 3" for m in range(16)} | {(25, m): "Zen 4" for m in (*range(16, 32), *range(160, 176))}
    design |= {(26, m): "Zen 5" for m in range(256)} | {(6, 143): "Sapphire Rapids", (6, 207): "Emerald Rapids",
                                                          (6, 106): "Ice Lake", (6, 85): "Skylake/Cascade Lake"}
    name = design.get((family, model), "")
    return ", ".join(x for x in (name, f"family {family} model {model}", isa) if x)


def describe(*packages: str, note: str = "") -> str:
    """`machine: <cpu>, <n> cores[ (<note>)], python <v>, <package> <v>, ...; load average <x> (...)`.

    A package that cannot be looked up reads "?" rather than failing the benchmark.
    """
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            info = dict(line.split(":", 1) for line in f.read().split("\n\n")[0].splitlines() if ":" in line)
        info = {k.strip(): v.strip() for k, v in info.items()}
        cpu = f"{info['model name']} ({kind(info)})"
    except (OSError, KeyError, ValueError):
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
