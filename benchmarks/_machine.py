"""The machine line every benchmark prints (shared: the figures mean little without it)."""

import atexit
import os
import platform
import re
from importlib.metadata import version


# Which core design a (vendor, family, model) is: the kind of these shared machines changes between sessions,
# and "AMD EPYC" alone names both a Zen 3 (AVX2 only) and a Zen 4 (AVX-512).
def kind(info: dict) -> str:
    """'Zen 4, family 25 model 17, AVX-512' from /proc/cpuinfo's first processor."""
    family, model = int(info.get("cpu family", -1)), int(info.get("model", -1))
    flags = info.get("flags", "").split()
    isa = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "no AVX2"
    design = {(23, m): "Zen" for m in (1, 17, 32)} | {(23, m): "Zen+" for m in (8, 24)}
    design |= {(23, m): "Zen 2" for m in (49, 96, 104, 113, 144, 160)}  # 1 is also a VM's generic "EPYC" model
    design |= {(25, m): "Zen 3" for m in range(16)} | {(25, m): "Zen 4" for m in (*range(16, 32), *range(160, 176))}
    design |= {(26, m): "Zen 5" for m in range(256)} | {(6, 143): "Sapphire Rapids", (6, 207): "Emerald Rapids",
                                                          (6, 106): "Ice Lake", (6, 85): "Skylake/Cascade Lake"}
    name = design.get((family, model), "")
    return ", ".join(x for x in (name, f"family {family} model {model}", isa) if x)


def cpuinfo() -> dict:
    """/proc/cpuinfo's first processor as a dict ({} off Linux)."""
    try:
        with open("/proc/cpuinfo") as f:
            lines = f.read().split("\n\n")[0].splitlines()
    except OSError:
        return {}
    return {k.strip(): v.strip() for k, v in (line.split(":", 1) for line in lines if ":" in line)}


def _cpu_ticks() -> list[int] | None:
    """/proc/stat's machine-wide user nice system idle iowait irq softirq steal, or None off Linux."""
    try:
        with open("/proc/stat") as f:
            return [int(x) for x in f.readline().split()[1:9]]
    except (OSError, ValueError):
        return None


def steal_line(start: list[int] | None, now: list[int] | None) -> str | None:
    """The share of the CPU time this VM's cores wanted that the hypervisor gave to other guests
    (steal), between two _cpu_ticks(); None where it cannot tell or the cores stayed idle."""
    if start is None or now is None:
        return None
    user, nice, system, _, _, irq, softirq, steal = (b - a for a, b in zip(start, now))
    wanted = user + nice + system + irq + softirq + steal
    if wanted <= 0:
        return None
    return (f"host steal: {steal / wanted:.0%} of the CPU time this machine's cores wanted during the run went "
            f"to other guests of the host, and the figures above are slowed by it (0% where the host has cores "
            f"to spare)")


def _print_steal(start) -> None:
    line = steal_line(start, _cpu_ticks())
    if line:
        print(line)


def describe(*packages: str, note: str = "") -> str:
    """`machine: <cpu>, <n> cores[ (<note>)], python <v>, <package> <v>, ...; load average <x> (...)`.

    A package that cannot be looked up reads "?" rather than failing the benchmark. At exit the
    benchmark also prints the host's steal over its run (steal_line): on a shared cloud host the
    cores themselves are shared, which the load average does not show.
    """
    atexit.register(_print_steal, _cpu_ticks())
    info = cpuinfo()
    cpu = f"{info['model name']} ({kind(info)})" if "model name" in info else platform.processor() or platform.machine()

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


def short_name(info: dict | None = None) -> str:
    """The core design in a file name's form ('zen5', 'sapphire_rapids'; the model name where the design is
    not known), of `info` (default: this machine's cpuinfo()): the Makefile's `bench` names its scaling
    plot by it."""
    info = cpuinfo() if info is None else info
    design = kind(info).split(", family")[0]
    design = design if not design.startswith("family") else info.get("model name", platform.machine() or "cpu")
    return re.sub(r"[^a-z0-9]+", "_", design.lower().replace("zen ", "zen")).strip("_")


if __name__ == "__main__":
    print(short_name())
