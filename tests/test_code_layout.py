"""The house rules, checked on the code itself: file and function sizes, the package layers,
no private names across packages, every imported package declared, ruff and mypy clean."""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.name for p in (ROOT / "src").iterdir() if (p / "package.xml").exists())
MAX_FILE_LINES = 400
MAX_FUNCTION_LINES = 80
#: Which of the project's packages each package may import (the layers, bottom up).
ALLOWED = {
    "planar_quad_common": set(),
    "quad_sim": {"planar_quad_common"},
    "gym_sim": {"planar_quad_common"},
    "suppressor_node": {"planar_quad_common"},
    # the command memory of ppo_filtered is the suppressor's smoother; training runs its wrapper
    "policy_node": {"planar_quad_common", "quad_sim", "gym_sim", "suppressor_node"},
    "analyzer_node": {"planar_quad_common", "quad_sim", "gym_sim", "policy_node"},
    # training stands above what it trains for (the node's policies, the suppressor's wrapper)
    "policy_training": {"planar_quad_common", "quad_sim", "gym_sim", "suppressor_node", "policy_node"},
    "planar_quad_eval": {
        "planar_quad_common",
        "quad_sim",
        "gym_sim",
        "suppressor_node",
        "policy_node",
        "analyzer_node",
        "policy_training",
    },
}
#: package.xml key of every third-party module the code imports (rosdep names; ``-pip``: pip only).
DEPEND_KEY = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "tqdm": "python3-tqdm",
    "torch": "python3-torch",
    "control": "python3-control-pip",
    "rosbags": "python3-rosbags-pip",
    "ray": "python3-ray-pip",
    "zstandard": "python3-zstandard",
    "lz4": "python3-lz4",
    "mcap": "python3-mcap-pip",
    "mcap_ros2": "python3-mcap-ros2-support-pip",
    "gymnasium": "python3-gymnasium-pip",
    "stable_baselines3": "python3-stable-baselines3-pip",
    "pink": "python3-pink-noise-rl-pip",
    "onnxruntime": "python3-onnxruntime-pip",
}


def _python_files(*roots: str) -> list[Path]:
    return sorted(f for r in roots for f in (ROOT / r).rglob("*.py") if "__pycache__" not in f.parts)


def _imports(tree: ast.AST) -> list[tuple[str, list[str]]]:
    """``(module, names)`` of every absolute import in ``tree``."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.module, [a.name for a in node.names]))
    return out


def _package_modules(pkg: str) -> dict[str, ast.AST]:
    base = ROOT / "src" / pkg
    return {
        ".".join(f.relative_to(base).with_suffix("").parts).removesuffix(".__init__"): ast.parse(
            f.read_text()
        )
        for f in _python_files(f"src/{pkg}/{pkg}")
    }


def test_no_file_over_the_limit():
    long = {
        str(f.relative_to(ROOT)): n
        for f in _python_files("src", "tests", "bench")
        if (n := len(f.read_text().splitlines())) > MAX_FILE_LINES
    }
    assert not long, f"files over {MAX_FILE_LINES} lines: {long}"


def test_no_function_over_the_limit():
    long = {}
    for f in _python_files("src", "tests", "bench"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long[f"{f.relative_to(ROOT)}:{node.lineno} {node.name}"] = n
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines: {long}"


def test_packages_import_only_the_layers_below_them():
    assert set(PACKAGES) == set(ALLOWED), "a package without a layer in ALLOWED"
    upward = []
    for pkg in PACKAGES:
        for mod, tree in _package_modules(pkg).items():
            for name, _ in _imports(tree):
                top = name.split(".")[0]
                if top in ALLOWED and top != pkg and top not in ALLOWED[pkg]:
                    upward.append(f"{pkg}.{mod} imports {name}")
    assert not upward, upward


def test_no_import_cycle_between_modules():
    graph: dict[str, set[str]] = {}
    for pkg in PACKAGES:
        for mod, tree in _package_modules(pkg).items():
            graph[mod] = {name for name, _ in _imports(tree)} | {
                f"{name}.{n}" for name, names in _imports(tree) for n in names
            }
    graph = {m: {d for d in deps if d in graph and d != m} for m, deps in graph.items()}
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> list[str] | None:
        state[m] = 1
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                return [*path, m, d]
            if d not in state and (cycle := visit(d, [*path, m])):
                return cycle
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            cycle = visit(m, [])
            assert cycle is None, " -> ".join(cycle)


def test_no_private_name_imported_from_another_package():
    private = []
    for f in _python_files("src", "tests", "bench"):
        own = f.relative_to(ROOT).parts[1] if f.parts[len(ROOT.parts)] == "src" else None
        for name, names in _imports(ast.parse(f.read_text())):
            if name.split(".")[0] != own:
                private += [f"{f.relative_to(ROOT)}: {name}.{n}" for n in names if n.startswith("_")]
    assert not private, private


def _declared(pkg: str) -> set[str]:
    text = (ROOT / "src" / pkg / "package.xml").read_text()
    return set(re.findall(r"<(?:exec_|build_|test_)?depend>([^<]+)</", text))


def _needed(pkg: str) -> set[str]:
    """The package.xml keys of every package ``pkg``'s code imports (the standard library aside)."""
    std = set(sys.stdlib_module_names)
    needed = set()
    for tree in _package_modules(pkg).values():
        for name, _ in _imports(tree):
            top = name.split(".")[0]
            if top not in std and top != pkg:
                needed.add(DEPEND_KEY.get(top, top))
    return needed


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_declares_every_package_the_code_imports(pkg):
    missing = sorted(_needed(pkg) - _declared(pkg))
    assert not missing, f"{pkg}/package.xml lacks {missing}"


def _tool(name: str) -> str:
    exe = shutil.which(name) or str(Path(sys.executable).with_name(name))
    if not Path(exe).exists():
        pytest.fail(f"{name} is not installed (ros2_ws/requirements.txt lists it)")
    return exe


@pytest.mark.parametrize("args", [["check"], ["format", "--check", "--diff"]], ids=["lint", "format"])
def test_ruff_is_clean(args):
    out = subprocess.run([_tool("ruff"), *args, "."], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]


def test_mypy_is_clean_on_the_shared_package_and_the_pure_cores():
    out = subprocess.run([_tool("mypy")], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]


#: The rooms every protocol folder of ``planar_quad_eval.protocols`` has.
PROTOCOL_ROOMS = {"plan", "summary", "report", "cli"}
#: At most this many floors in ``planar_quad_eval`` (a module stands above all it imports).
MAX_FLOORS = 6


def _eval_imports() -> dict[str, set[str]]:
    """Each ``planar_quad_eval`` module and the package's modules it imports (function-level
    imports included; ``from pkg import module`` counts as importing that module)."""
    full = _package_modules("planar_quad_eval")
    out = {}
    for m, tree in full.items():
        deps = set()
        for name, names in _imports(tree):
            deps |= {d for d in (name, *(f"{name}.{n}" for n in names)) if d in full and d != m}
        out[m] = deps
    return out


def test_planar_quad_eval_has_two_wings_and_every_protocol_the_same_rooms():
    base = ROOT / "src/planar_quad_eval/planar_quad_eval"
    protocols = sorted(p.name for p in (base / "protocols").iterdir() if (p / "__init__.py").exists())
    assert protocols == ["ci3", "field", "gym", "h2h", "sweep", "synthetic"]
    for p in protocols:
        rooms = {f.stem for f in (base / "protocols" / p).glob("*.py")}
        assert PROTOCOL_ROOMS <= rooms, f"protocols/{p} lacks {PROTOCOL_ROOMS - rooms}"
    loose = {f.stem for f in base.glob("*.py")}
    assert loose == {"__init__", "paper", "report_diff", "suite"}, loose


def test_the_graph_wing_never_imports_a_protocol_and_no_protocol_the_suite():
    up = []
    for m, deps in _eval_imports().items():
        if m.startswith("planar_quad_eval.graph"):
            up += [
                f"{m} -> {d}"
                for d in deps
                if d.startswith(("planar_quad_eval.protocols", "planar_quad_eval.suite"))
            ]
        if m.startswith("planar_quad_eval.protocols"):
            up += [f"{m} -> {d}" for d in deps if d == "planar_quad_eval.suite"]
    assert not up, up


def test_planar_quad_eval_stands_on_at_most_six_floors():
    graph = _eval_imports()
    floors: dict[str, int] = {}

    def floor(m: str) -> int:
        if m not in floors:
            floors[m] = 0  # a cycle would recurse; test_no_import_cycle_between_modules names it
            floors[m] = 1 + max((floor(d) for d in graph[m]), default=0)
        return floors[m]

    top = max(graph, key=floor)
    assert floor(top) <= MAX_FLOORS, f"{top} stands on floor {floor(top)}"


def test_the_head_to_head_followed_from_its_cli_enters_neither_the_sweep_nor_ci3():
    graph = _eval_imports()
    seen, todo = set(), ["planar_quad_eval.protocols.h2h.cli"]
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo += sorted(graph[m])
    foreign = sorted(
        m
        for m in seen
        if m.startswith(("planar_quad_eval.protocols.sweep", "planar_quad_eval.protocols.ci3"))
    )
    assert not foreign, foreign


#: Dependencies a package runs without importing them by name: message packages a node loads by
#: type name (the recorder's ``/clock``).
RUNTIME_ONLY = {"rosgraph_msgs"}


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_declares_only_what_the_package_runs(pkg):
    """The package a robot runs declares only what it runs (training's needs are training's)."""
    text = (ROOT / "src" / pkg / "package.xml").read_text()
    extra = sorted(set(re.findall(r"<exec_depend>([^<]+)</", text)) - _needed(pkg) - RUNTIME_ONLY)
    assert not extra, f"{pkg}/package.xml declares {extra}, which its code never imports"
