"""The package's layers: no module imports a layer above its own, and there are no import cycles.

Layers, lowest first: (errors | crtk) < autocamera < model < sim < controllers < loop < engine
< (server | tasks) < studies < cli < app (docs/architecture.md draws them). server and tasks share a
rank and must not import each other: the API's server and the tasks both use the engine, neither the
other. crtk (the API's protocol and client), the autocamera and the masters import nothing of the
engine (the autocamera's rule sits low so that the engine can run it in its own loop too; the
masters rank with the engine, and import only crtk). The viser app imports only names a subpackage
exports in its ``__all__``.
"""

import ast
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: group -> rank; groups of equal rank may not import each other.
RANKS = {
    "errors": 0,
    "crtk": 0,  # the API's protocol and client: imports nothing of the engine (test below)
    "autocamera": 1,  # a program on the API, run by the engine too: imports only telemanip.crtk
    "model": 2,
    "sim": 3,
    "controllers": 4,
    "loop": 5,
    "engine": 6,  # the live session and its pipeline, the patient, the session log
    "masters": 6,  # programs on the API (the rule below: they import only telemanip.crtk)
    "server": 7,  # the engine served: the API's server, the engine's process, headless
    "tasks": 7,  # the tasks and their scores, run on the engine
    "studies": 8,  # comparisons, sweeps, benchmarks: over everything below
    "cli": 9,
    "app": 10,
}


#: The repository's app/ folder is installed as this package (pyproject.toml's package-dir).
APP_PACKAGE = "telemanip_app"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    if parts[0] == "app":
        parts[0] = APP_PACKAGE
    return ".".join(parts)


def group_of(module: str) -> str | None:
    """The layer a module belongs to, or None for the package root and foreign modules."""
    parts = module.split(".")
    if parts[0] == APP_PACKAGE:
        return "app"
    if parts[0] != "telemanip" or len(parts) < 2:
        return None
    return parts[1] if parts[1] in RANKS else None


def imported_modules(source: str, module: str, is_package: bool = False) -> list[tuple[str, list[str], int, bool]]:
    """(module, names, line, at_top_level) of every import in a source text, relative ones resolved."""
    tree = ast.parse(source)
    top_level = {id(node) for node in tree.body}
    # imports for type checking only still tie the modules together: a cycle through them is a cycle
    for node in tree.body:
        if isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
            top_level |= {id(child) for child in node.body}
    package = module if is_package else module.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(alias.name, [], node.lineno, id(node) in top_level) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            found.append((base, [alias.name for alias in node.names], node.lineno, id(node) in top_level))
    return found


def sources() -> list[Path]:
    return sorted((ROOT / "telemanip").rglob("*.py")) + sorted((ROOT / "app").rglob("*.py"))


def imports_of(path: Path) -> list[tuple[str, list[str], int, bool]]:
    return imported_modules(path.read_text(), module_name(path), path.name == "__init__.py")


def upward_imports(module: str, imports: list[tuple[str, list[str], int, bool]]) -> list[str]:
    """Every import of a module that runs up a layer or across one rank, as 'line importer -> imported'."""
    importer = group_of(module)
    if importer is None:
        return []
    bad = []
    for target, names, line, top in imports:
        # `from telemanip.model import robot` names a submodule: judge the submodule's layer.
        candidates = [target] + [f"{target}.{name}" for name in names]
        for imported in {group_of(c) for c in candidates} - {None}:
            if (importer, imported) == ("cli", "app") and not top:
                continue  # `telemanip serve` starts the app; deferred, so the library never loads viser
            rank, own = RANKS[imported], RANKS[importer]
            if rank > own or (rank == own and imported != importer):
                bad.append(f"{module}:{line} {importer} -> {imported} ({target})")
    return bad


def test_every_module_is_in_a_layer():
    strays = [module_name(p) for p in sources() if group_of(module_name(p)) is None and module_name(p) != "telemanip"]
    assert strays == [], f"modules outside every layer: {strays}"


def test_nothing_imports_the_app_by_the_folders_generic_name():
    # `app` is only the repository's folder name; installed, it is telemanip_app
    generic = [
        f"{module_name(path)}:{line} imports {target}"
        for path in sources()
        for target, _, line, _ in imports_of(path)
        if target == "app" or target.startswith("app.")
    ]
    assert generic == []


def test_no_import_runs_up_a_layer():
    bad = [line for path in sources() for line in upward_imports(module_name(path), imports_of(path))]
    assert bad == []


@pytest.mark.parametrize(
    ("module", "source", "expected"),
    [
        ("telemanip.model.fake", "from telemanip.loop import Simulation", ["model -> loop"]),
        ("telemanip.sim.fake", "from telemanip.controllers import base", ["sim -> controllers"]),
        ("telemanip.engine.fake", "def f():\n    from telemanip.studies import compare", ["engine -> studies"]),
        ("telemanip.engine.fake", "from telemanip.server.api_server import ApiServer", ["engine -> server"]),
        ("telemanip.server.fake", "from telemanip.tasks import score_path", ["server -> tasks"]),
        ("telemanip.tasks.fake", "from telemanip.server import RemoteSession", ["tasks -> server"]),
        ("telemanip.studies.fake", "from telemanip.tasks import score_path\nfrom ..server import ApiServer", []),
        ("telemanip.cli", "import telemanip_app.main", ["cli -> app"]),
        ("telemanip.sim.fake", "from ..model import robot\nfrom . import plant", []),
        ("telemanip.model.fake", "from ..sim import plant", ["model -> sim"]),
    ],
)
def test_the_checker_catches_upward_imports(module, source, expected):
    # The checker must flag these, or the test above proves nothing.
    found = upward_imports(module, imported_modules(source, module))
    assert [entry.split(" ", 1)[1].split(" (")[0] for entry in found] == expected


def test_no_import_cycles():
    graph: dict[str, set[str]] = {}
    modules = {module_name(p): p for p in sources()}
    for module, path in modules.items():
        edges = set()
        for target, names, _, top in imports_of(path):
            if not top:
                continue  # a deferred import inside a function cannot close a cycle at import time
            for candidate in [target] + [f"{target}.{n}" for n in names]:
                if candidate in modules and candidate != module:
                    edges.add(candidate)
        graph[module] = edges
    # A package's __init__ importing its own submodules is not a cycle in the layer sense.
    for module in graph:
        graph[module] = {t for t in graph[module] if not t.startswith(module + ".")}
    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(node: str, stack: list[str]) -> bool:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle.extend(stack[stack.index(nxt) :] + [node, nxt] if nxt in stack else [node, nxt])
                return True
            if state.get(nxt) is None and visit(nxt, stack + [node]):
                return True
        state[node] = 2
        return False

    for module in sorted(graph):
        if state.get(module) is None and visit(module, []):
            break
    assert cycle == [], f"import cycle: {' -> '.join(cycle)}"


@pytest.mark.parametrize("path", sorted((ROOT / "app").rglob("*.py")), ids=lambda p: p.name)
def test_app_imports_only_public_names(path):
    private = []
    for target, names, line, _ in imports_of(path):
        if not target.startswith("telemanip."):  # the library's subpackages; the app's own modules are its own
            continue
        if target.count(".") != 1:
            private.append(f"line {line}: {target} is a module inside a subpackage")
            continue
        exported = getattr(importlib.import_module(target), "__all__", None)
        if exported is not None:
            private += [f"line {line}: {target}.{n} is not in __all__" for n in names if n not in exported]
    assert private == []


#: A module or class that names itself the batched form of another (``batch_plant.py``,
#: ``plant_batch.py``, ``batched_metrics.py``, ``class BatchPlant``): issue 21 took the last of them
#: out. One trial and a batch run the same code, (6,) or (6, N) arrays, so a batched form goes into
#: the module it batches. (``studies/batches.py`` groups runs into batches: it is not a twin.)
TWIN_MODULE = re.compile(r"(^|_)batch(ed)?(_|$)")
TWIN_CLASS = re.compile(r"^Batch(ed)?[A-Z]")


def test_no_batch_twin_of_a_module_or_a_class():
    modules = sorted(
        str(path.relative_to(ROOT)) for path in (ROOT / "telemanip").rglob("*.py") if TWIN_MODULE.search(path.stem)
    )
    assert modules == [], "write the batched form in the module itself, not beside it"
    classes = []
    for path in sorted((ROOT / "telemanip").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and TWIN_CLASS.match(node.name):
                classes.append(f"{path.relative_to(ROOT)}: class {node.name}")
    assert classes == [], "one class serves one trial and a batch (trials=N)"


#: Packages that are clients of the API: they may import only the API's own package.
API_CLIENTS = ("telemanip.crtk", "telemanip.masters", "telemanip.autocamera")


def engine_imports(module: str, imports: list[tuple[str, list[str], int, bool]]) -> list[str]:
    """Imports of the engine (any telemanip module outside the API's package) by an API client."""
    if not module.startswith(API_CLIENTS):
        return []
    own = ".".join(module.split(".")[:2])  # a client package may import itself and the protocol
    bad = []
    for target, names, line, _ in imports:
        for imported in [target] + [f"{target}.{name}" for name in names]:
            if imported.startswith(("telemanip.", "telemanip_app")) and not imported.startswith(
                ("telemanip.crtk", own)
            ):
                bad.append(f"{module}:{line} imports {imported}")
                break
        else:
            if target == "telemanip" and names:
                bad.append(f"{module}:{line} imports from the telemanip package root")
    return bad


def test_api_clients_import_nothing_of_the_engine():
    bad = [line for path in sources() for line in engine_imports(module_name(path), imports_of(path))]
    assert bad == []


@pytest.mark.parametrize(
    ("module", "source", "caught"),
    [
        ("telemanip.crtk.fake", "from telemanip.engine import session", True),
        ("telemanip.masters.fake", "import telemanip.model.robot", True),
        ("telemanip.masters.fake", "from telemanip.crtk import Arm", False),
        ("telemanip.crtk.fake", "from telemanip.crtk.keys import ECM", False),
        ("telemanip.masters.fake", "from telemanip.masters.rate_control import RateControl", False),
        ("telemanip.crtk.fake", "from telemanip.masters import MasterLoop", True),
        ("telemanip.autocamera.fake", "from telemanip.model.endoscope_camera import EndoscopeCamera", True),
        ("telemanip.autocamera.fake", "from telemanip.crtk.client import Arm", False),
    ],
)
def test_the_client_checker_catches_engine_imports(module, source, caught):
    assert bool(engine_imports(module, imported_modules(source, module))) == caught
