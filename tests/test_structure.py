"""The import structure (issue 13): no circles, sim2d depends on land.spec alone, land reaches sim2d
through land/sim.py alone, and a script uses another script only as a stage (its main()).

Every `import` and `from ... import` of land/, sim2d/, tools/ and the stage scripts is read with ast,
those inside functions too (a lazy import is still a dependency)."""

import ast
import importlib
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = {p.stem for p in ROOT.glob("*.py")}  # algorithm1, collect, evaluate, plan, reproduce, train
SEAM = "land.sim"  # the one module of land that imports sim2d


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def project_modules() -> dict[str, Path]:
    files = [p for d in ("land", "sim2d", "tools") for p in sorted((ROOT / d).rglob("*.py"))]
    return {module_name(p): p for p in files + sorted(ROOT.glob("*.py"))}


def imports(path: Path, modules: dict) -> set[str]:
    """The project modules that `path` imports. `from X import Y` is X.Y where that is a module, else
    X; a module's own packages are left out (Python loads them first, whatever the module imports)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from . import x, from .x import y
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([node.module] if node.module else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        else:
            continue
        for target in targets:
            while target and target not in modules:  # land.spec.X -> land.spec; numpy -> ''
                target = target.rpartition(".")[0]
            if target and target != name and not name.startswith(target + "."):
                found.add(target)
    return found


def graph() -> dict[str, set[str]]:
    modules = project_modules()
    return {name: imports(path, modules) for name, path in modules.items()}


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected component of more than one module (Tarjan), sorted."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return sorted(found)


def test_the_graph_sees_lazy_and_relative_imports():
    g = graph()
    assert {"land.spec", "land.model", "land.rollout"} <= g["land.planner"]  # relative, at the top
    assert {"land.spec", "land.jackal.protocol"} <= g["land.jackal.robot_side"]  # relative, one level up
    assert "land.kernels" in g["land.rollout"]
    assert {"land.sim", "land.jackal.driver"} <= g["land.drive"]  # inside make_robot
    assert "land.sim" in g["land.policies"] and "land.sim" in g["land.jackal.camera"]  # inside functions
    assert g["sim2d"] >= {"sim2d.env", "sim2d.scene", "sim2d.scripted"}


def test_a_circle_is_found():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle():
    assert cycles(graph()) == []


LEAVES = {"land.spec", "land.native"}  # the constants and the C build: what sim2d may use of land


def test_sim2d_imports_nothing_of_land_but_its_leaves():
    g = graph()
    bad = {m: sorted(t for t in ts if t.split(".")[0] == "land" and t not in LEAVES)
           for m, ts in g.items() if m.split(".")[0] == "sim2d"}
    assert {m: t for m, t in bad.items() if t} == {}
    assert {leaf: sorted(g[leaf]) for leaf in LEAVES if g[leaf]} == {}  # leaves: nothing of the project


def test_land_reaches_sim2d_through_one_module():
    g = graph()
    assert {m for m, ts in g.items() if m.startswith("land") and any(t.startswith("sim2d") for t in ts)} == {SEAM}


def test_land_imports_no_script():
    g = graph()
    assert {m: sorted(ts & SCRIPTS) for m, ts in g.items() if m.startswith("land") and ts & SCRIPTS} == {}


def test_a_script_uses_another_script_only_as_a_stage():
    """algorithm1.py, reproduce.py and tools/ run collect/train/evaluate as stages: their config class
    (XConfig), given to land.stages.step, which calls run(config), or their main(argv); any other name
    they need lives in land/ or sim2d/ (issue 13: no script imports another for helpers)."""
    used = []
    for name, path in project_modules().items():
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module in SCRIPTS and not node.level:
                used.append(f"{name}: from {node.module} import {', '.join(a.name for a in node.names)}")
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in SCRIPTS
                    and node.attr not in ("main", "run") and not node.attr.endswith("Config")
                    and node.value.id != name):
                imported = any(isinstance(n, ast.Import) and node.value.id in {a.name for a in n.names}
                               for n in ast.walk(tree))
                if imported:
                    used.append(f"{name}: {node.value.id}.{node.attr}")
    assert used == []


def test_every_benchmark_imports_and_names_the_cpu_kind(monkeypatch):
    """Benchmarks run by hand, so nothing else notices when a refactor breaks one's imports (scaling.py
    imported a function that had moved); and their machine line must say which kind of CPU it was."""
    bench = ROOT / "benchmarks"
    monkeypatch.syspath_prepend(str(bench))
    environ = dict(os.environ)  # sim_speed.py pins OMP_NUM_THREADS=1 as it imports: not for the later tests
    try:
        for path in sorted(bench.glob("*.py")):
            importlib.import_module(path.stem)  # each guards its work behind __main__
    finally:
        os.environ.clear()
        os.environ.update(environ)
    from _machine import kind
    zen3 = {"cpu family": "25", "model": "1", "flags": "fpu avx2 fma"}
    assert kind(zen3) == "Zen 3, family 25 model 1, AVX2"
    assert kind({"cpu family": "25", "model": "17", "flags": "avx2 avx512f"}) == "Zen 4, family 25 model 17, AVX-512"
    assert kind({"cpu family": "6", "model": "143", "flags": "avx2 avx512f"}).startswith("Sapphire Rapids")
    assert kind({"cpu family": "23", "model": "1", "flags": "avx2"}) == "Zen, family 23 model 1, AVX2"
    from _machine import short_name  # `make bench`'s scaling plot is named by it
    assert short_name(zen3) == "zen3"
    assert short_name({"cpu family": "6", "model": "143", "flags": "avx512f"}) == "sapphire_rapids"
    assert short_name({"cpu family": "6", "model": "1", "model name": "Intel(R) Xeon(R) Processor"}) == \
        "intel_r_xeon_r_processor"  # a design it does not know: the model name
    from _machine import steal_line
    start = [100, 0, 10, 500, 0, 0, 0, 40]  # user nice system idle iowait irq softirq steal
    assert steal_line(start, [190, 0, 20, 500, 0, 0, 0, 140]).startswith("host steal: 50% of")  # 100 of 200
    assert steal_line(start, start) is None and steal_line(None, start) is None  # idle throughout; off Linux
