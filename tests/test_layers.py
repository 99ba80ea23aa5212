"""The layering the README promises, checked on the source: decision/, data/ and rollout/
never reach into a simulator backend (neither directly nor through anything they import),
nothing outside sim/ probes a simulator with getattr/hasattr, and importing the core pulls in
no heavy optional stack."""

from __future__ import annotations

import ast
import subprocess
import sys
from collections import deque
from pathlib import Path

import compassnav

PACKAGE = Path(compassnav.__file__).parent
BACKEND_NEUTRAL_LAYERS = ("decision", "data", "rollout")
BACKEND_PREFIX = "compassnav.sim.procedural"
HEAVY_OPTIONAL = ("torch", "ray", "transformers", "datasets", "matplotlib")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
    return names


def test_decision_and_data_use_only_the_backend_neutral_simulator() -> None:
    offenders = {
        str(path.relative_to(PACKAGE)): sorted(m for m in _imports(path) if m.startswith(BACKEND_PREFIX))
        for layer in BACKEND_NEUTRAL_LAYERS
        for path in (PACKAGE / layer).rglob("*.py")
    }
    assert {k: v for k, v in offenders.items() if v} == {}


def test_importing_the_core_and_the_cli_loads_no_heavy_optional_stack() -> None:
    code = (
        "import sys\n"
        "import compassnav.sim, compassnav.decision, compassnav.reward, compassnav.data.gendata, compassnav.cli.main\n"
        f"print(','.join(m for m in {HEAVY_OPTIONAL!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


# -- the import closure ----------------------------------------------------------------------
# What importing a module runs: its module-level imports (also inside if/try/with and class
# bodies, not inside functions, where compassnav.sim.factory imports the procedural backend
# lazily, nor under ``if TYPE_CHECKING:``), the __init__ of every parent package of what it
# imports, and the submodules a ``from package import name`` names.

SIM_INIT = "compassnav.sim"



def _module_path(name: str) -> Path | None:
    if name != "compassnav" and not name.startswith("compassnav."):
        return None
    base = PACKAGE.joinpath(*name.split(".")[1:])
    for path in (base / "__init__.py", base.with_suffix(".py")):
        if path.is_file():
            return path
    return None


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _runtime_imports(name: str) -> set[str]:
    """compassnav modules that importing ``name`` imports directly (parents included)."""
    path = _module_path(name)
    assert path is not None, name
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def add(module: str) -> None:
        parts = module.split(".")
        for k in range(1, len(parts) + 1):  # importing a.b.c runs a, a.b and a.b.c
            if _module_path(".".join(parts[:k])) is not None:
                found.add(".".join(parts[:k]))

    def visit(stmts: list[ast.stmt]) -> None:
        for node in stmts:
            if isinstance(node, ast.Import):
                for alias in node.names:
                    add(alias.name)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    module = ".".join(base + ([node.module] if node.module else []))
                else:
                    module = node.module or ""
                add(module)
                for alias in node.names:
                    if _module_path(f"{module}.{alias.name}") is not None:
                        add(f"{module}.{alias.name}")
            elif isinstance(node, ast.If):
                if not _is_type_checking(node.test):
                    visit(node.body)
                visit(node.orelse)
            elif isinstance(node, ast.Try):
                visit(node.body)
                for h in node.handlers:
                    visit(h.body)
                visit(node.orelse)
                visit(node.finalbody)
            elif isinstance(node, (ast.With, ast.ClassDef)):
                visit(node.body)

    visit(ast.parse(path.read_text(), filename=str(path)).body)
    found.discard(name)
    return found


def _closure(roots: list[str], leaves: frozenset[str] = frozenset()) -> dict[str, str | None]:
    """Every compassnav module importing ``roots`` runs -> the module that imported it first
    (breadth first, so following the parents gives a shortest chain). ``leaves`` are reached
    but not followed."""
    parent: dict[str, str | None] = dict.fromkeys(roots)
    queue = deque(roots)
    while queue:
        name = queue.popleft()
        if name in leaves:
            continue
        for dep in sorted(_runtime_imports(name)):
            if dep not in parent:
                parent[dep] = name
                queue.append(dep)
    return parent


def _chain(parent: dict[str, str | None], name: str) -> str:
    chain = [name]
    while parent[chain[-1]] is not None:
        chain.append(parent[chain[-1]])  # type: ignore[arg-type]
    return " <- ".join(chain)


def _layer_modules() -> list[str]:
    mods = []
    for layer in BACKEND_NEUTRAL_LAYERS:
        for path in sorted((PACKAGE / layer).rglob("*.py")):
            rel = path.relative_to(PACKAGE).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            mods.append(".".join(("compassnav", *parts)))
    return mods


def _backend_offenders(parent: dict[str, str | None]) -> list[str]:
    return [_chain(parent, m) for m in sorted(parent) if m.startswith(BACKEND_PREFIX)]


def test_the_closure_walk_sees_what_python_imports() -> None:
    """The AST walk finds the modules a real import loads (a walk that missed imports would
    pass everything)."""
    roots = ["compassnav.rollout", "compassnav.data.gendata"]
    code = (
        "import sys\n"
        f"for m in {roots!r}: __import__(m)\n"
        "print(' '.join(sorted(m for m in sys.modules if m.startswith('compassnav'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = set(out.stdout.split())
    walked = set(_closure(roots))
    assert walked <= loaded, sorted(walked - loaded)
    # what Python loads beyond the walk comes from inside functions (lazy imports) or from
    # __init__ files of packages Python enters on its own: nothing the walk could miss silently
    assert "compassnav.sim.kinematics" in walked and "compassnav.decision.apm" in walked


def test_backend_neutral_layers_reach_no_backend_beyond_the_sim_package_init() -> None:
    """Transitively, through every compassnav module they import, decision/, data/ and
    rollout/ never import compassnav.sim.procedural (not following compassnav/sim/__init__.py,
    which the next test covers)."""
    parent = _closure(_layer_modules(), leaves=frozenset({SIM_INIT}))
    assert _backend_offenders(parent) == []


def test_backend_neutral_layers_import_closure_has_no_backend() -> None:
    """The whole import closure, package __init__ files included (AST walk), and what a
    fresh interpreter has loaded after importing the layers."""
    parent = _closure(_layer_modules())
    code = (
        "import sys\n"
        "import compassnav.decision, compassnav.data.gendata, compassnav.data.distill, compassnav.rollout\n"
        f"print(' '.join(sorted(m for m in sys.modules if m.startswith({BACKEND_PREFIX!r}))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert (_backend_offenders(parent), out.stdout.split()) == ([], [])


# -- no simulator probing ----------------------------------------------------------------------


def _probes(path: Path, root: Path = PACKAGE) -> list[str]:
    """getattr/hasattr calls whose object is a name or attribute mentioning ``sim``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    hits = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id in ("getattr", "hasattr") and node.args
                and isinstance(node.args[0], (ast.Name, ast.Attribute))
                and "sim" in ast.unparse(node.args[0]).lower()):
            hits.append(f"{path.relative_to(root)}:{node.lineno}: {ast.unparse(node)}")
    return hits


def test_the_probe_check_catches_a_probe(tmp_path: Path) -> None:
    src = tmp_path / "probe.py"
    src.write_text("def f(self, sim):\n    getattr(sim, 'house', None)\n    hasattr(self.sim, 'mesh')\n"
                   "    getattr(sample, 'id')\n")
    hits = [h.split(": ", 1)[1] for h in _probes(src, tmp_path)]
    assert hits == ["getattr(sim, 'house', None)", "hasattr(self.sim, 'mesh')"]


def test_nothing_outside_sim_probes_a_simulator() -> None:
    hits = [h for path in sorted(PACKAGE.rglob("*.py")) if "sim" not in path.relative_to(PACKAGE).parts[:1]
            for h in _probes(path)]
    assert hits == []


# -- the subpackage graph: every import, lazy ones inside functions included ------------------
# An arrow a -> b: some module of compassnav/a imports something of compassnav/b, at module
# level or inside a function (a lazy import is still a dependency: it only runs later).


def _subpackage_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if parts[0] == "compassnav" and len(parts) > 1 else None


def _all_imports(path: Path) -> set[str]:
    """Every compassnav module ``path`` imports, anywhere in it (relative imports resolved)."""
    rel = path.relative_to(PACKAGE)
    package = ".".join(("compassnav", *rel.parts[:-1]))
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                found.add(".".join(base + ([node.module] if node.module else [])))
            elif node.module:
                found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return {m for m in found if m == "compassnav" or m.startswith("compassnav.")}


def _subpackage_graph() -> dict[str, dict[str, list[str]]]:
    """``{a: {b: [files of a importing b]}}`` over compassnav's subpackages (a top-level
    module such as ``config.py`` is its own node)."""
    graph: dict[str, dict[str, list[str]]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        src = rel.parts[0].removesuffix(".py")
        graph.setdefault(src, {})
        for module in _all_imports(path):
            dst = _subpackage_of(module)
            if dst is not None and dst != src:
                graph[src].setdefault(dst, []).append(str(rel))
    return graph


def _reaches(graph: dict[str, dict[str, list[str]]], start: str) -> dict[str, str]:
    """Every subpackage ``start`` depends on, directly or not -> the one it was reached from."""
    via: dict[str, str] = {}
    stack = [start]
    while stack:
        here = stack.pop()
        for dst in sorted(graph.get(here, {})):
            if dst not in via:
                via[dst] = here
                stack.append(dst)
    return via


def _cycles(graph: dict[str, dict[str, list[str]]]) -> list[str]:
    """One line per subpackage that reaches itself, naming the path back."""
    out = []
    for start in sorted(graph):
        via = _reaches(graph, start)
        if start in via:
            chain, here = [start], via[start]
            while here != start:
                chain.append(here)
                here = via[here]
            out.append(" <- ".join([*chain, start]))
    return out


def test_the_subpackage_graph_sees_lazy_imports_and_finds_a_cycle() -> None:
    """The walk counts imports inside functions (``compassnav train evaluate`` imports the
    model layer only inside its command) and the cycle finder reports a circle it is given."""
    graph = _subpackage_graph()
    assert "rollout" in graph["data"] and "endpoint" in graph["policy"] and "models" in graph["train"]
    assert "cli/train.py" in graph["cli"]["models"]
    assert not any(m.startswith("compassnav.models") for m in _runtime_imports("compassnav.cli.train"))  # lazy only
    toy = {"a": {"b": ["a/x.py"]}, "b": {"c": ["b/y.py"]}, "c": {"a": ["c/z.py"]}, "d": {"a": ["d/w.py"]}}
    assert _cycles(toy) == ["a <- c <- b <- a", "b <- a <- c <- b", "c <- b <- a <- c"]
    assert _cycles({"a": {"b": ["a/x.py"]}, "b": {}}) == []


def test_policy_imports_no_data() -> None:
    """A runtime policy does not stand on the dataset generator: nothing policy/ imports,
    directly or through another subpackage, lazily or not, is compassnav.data."""
    graph = _subpackage_graph()
    assert "data" not in graph["policy"], graph["policy"].get("data")
    assert "data" not in _reaches(graph, "policy")


def test_train_and_policy_do_not_import_each_other() -> None:
    """Both stand on the model layer (compassnav.models), not on each other."""
    graph = _subpackage_graph()
    assert ("policy" in graph["train"], "train" in graph["policy"]) == (False, False), (
        graph["train"].get("policy"), graph["policy"].get("train"))
    assert "policy" not in _reaches(graph, "train") and "train" not in _reaches(graph, "policy")


def test_no_import_circle_between_subpackages() -> None:
    assert _cycles(_subpackage_graph()) == []


LOW_LAYERS = {"prompts": {"config"}, "endpoint": {"config", "prompts"}, "models": {"config", "prompts"}}
"""The low layers and all they may import: prompts (templates, the answer grammar) is a
leaf; the chat endpoint and the model layer stand on it only (data -> endpoint,
policy -> models and endpoint, train -> models)."""


def test_the_endpoint_and_model_layers_sit_below_data_policy_and_train() -> None:
    graph = _subpackage_graph()
    assert {name: set(graph[name]) - allowed for name, allowed in LOW_LAYERS.items()} == dict.fromkeys(LOW_LAYERS, set())
    assert "endpoint" in graph["data"] and "models" not in graph["data"]
    assert "models" in graph["policy"] and "endpoint" in graph["policy"] and "models" in graph["train"]


def test_importing_the_endpoint_and_model_layers_loads_no_heavy_stack() -> None:
    """httpx, torch and transformers come with a client or a loaded checkpoint, not with the
    import (the policy and eval configs import both layers)."""
    code = (
        "import sys\n"
        "import compassnav.endpoint, compassnav.models, compassnav.prompts, compassnav.policy.openai, "
        "compassnav.policy.local, compassnav.data.distill\n"
        f"print(','.join(m for m in {(*HEAVY_OPTIONAL, 'httpx')!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def _module_graph() -> dict[str, dict[str, list[str]]]:
    """``{module: {module it imports: [its file]}}`` over every compassnav module, every
    import counted (lazy ones too); ``from a.b import name`` is an arrow to ``a.b`` (or to
    ``a.b.name`` when that is a module), and a module's own parent packages are left out
    (importing a submodule runs them; that is no dependency of the design)."""
    graph: dict[str, dict[str, list[str]]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
        name = ".".join(("compassnav", *parts))
        graph.setdefault(name, {})
        for module in _all_imports(path):
            while module and _module_path(module) is None:  # a name imported from a module
                module = module.rpartition(".")[0]
            if module and module != name and not name.startswith(module + "."):
                graph[name].setdefault(module, []).append(str(path.relative_to(PACKAGE)))
    return graph


def test_no_import_circle_between_modules() -> None:
    """Inside a subpackage too (data/teacher.py and data/distill.py imported each other):
    distillation's run is in distill.py, which stands on teacher.py, not the reverse."""
    graph = _module_graph()
    assert "compassnav.data.teacher" in graph["compassnav.data.distill"]
    assert "compassnav.data.distill" not in graph["compassnav.data.teacher"]
    assert _cycles(graph) == []
