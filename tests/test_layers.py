"""Layer rules checked on the source of every project module (ast, nothing imported).

* No module reaches into another top-level package's private names: ``from cohort.validation
  import _describe`` inside ``protocols/`` (or ``cohort.validation._describe`` through an
  imported module, or a private module ``cohort._x``) is an error; what two packages share is
  public, in the lowest layer that needs it. A test under ``tests/<package>/`` belongs to
  ``<package>`` and may test its internals.
* ``infra/`` is the leaf: it imports only the standard library and PyYAML, nothing of the
  project.
* Layers point one way (:data:`MAY_IMPORT`, the table of ``ARCHITECTURE``'s layers): ``gait``
  never imports ``learning``, ``reports`` reads only the study-folder contract, and so on, lazy
  and type-checking imports included.
* No import cycle between project modules, hidden in a function or not.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Folders under the repository root that hold no project source.
SKIPPED = {"build", "dist", "node_modules"}

#: Offences known and left for their owners, as ``(file, what)`` with the reason. The tree test
#: fails on any other offence and on an entry that no longer occurs, so the list stays true.
KNOWN_PRIVATE_IMPORTS: dict[tuple[str, str], str] = {}

#: The packages that install under ``kneestudy.`` (``gait/`` is ``kneestudy.gait``).
LAYERS = ("infra", "cohort", "gait", "learning", "protocols", "reports")
#: What the infrastructure leaf may import besides the standard library.
LEAF = "infra"
LEAF_ALLOWED = {"yaml", LEAF}


#: The project packages each package may import besides itself (the CLI imports every layer).
MAY_IMPORT: dict[str, set[str]] = {
    "infra": set(),
    "cohort": {"infra"},
    "gait": {"infra", "cohort"},
    "learning": {"infra", "cohort", "gait"},
    "protocols": {"infra", "cohort", "gait", "learning"},
    "reports": {"infra"},
    "kneestudy": {"infra", "cohort", "gait", "learning", "protocols", "reports"},
}


def project_packages(root: Path = ROOT) -> set[str]:
    """Return the names of the top-level packages (folders with an ``__init__.py``)."""
    return {path.parent.name for path in root.glob("*/__init__.py")}


def project_files(root: Path = ROOT) -> Iterator[Path]:
    """Yield every project ``.py`` file, skipping hidden folders, virtual envs and builds."""
    for path in sorted(root.rglob("*.py")):
        parts = path.relative_to(root).parts
        hidden = any(part.startswith(".") for part in parts)
        if hidden or any(part in SKIPPED or part.endswith(".egg-info") for part in parts):
            continue
        yield path


def owner_of(path: Path, packages: set[str], root: Path = ROOT) -> str:
    """Return the top-level package a file belongs to (``tests/<package>/...`` → ``<package>``)."""
    parts = path.relative_to(root).parts
    if parts[0] == "tests" and len(parts) > 2 and parts[1] in packages:
        return parts[1]
    return parts[0]


def layer_parts(dotted: str) -> list[str]:
    """A module's dotted name from its layer down: ``kneestudy.gait.walker`` → ``["gait",
    "walker"]``, ``kneestudy.cli`` → ``["kneestudy", "cli"]``; other names split as they are."""
    parts = dotted.split(".")
    if parts[0] == "kneestudy" and len(parts) > 1 and parts[1] in LAYERS:
        return parts[1:]
    return parts


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _dotted(node: ast.expr) -> list[str] | None:
    """``a.b.c`` as ``["a", "b", "c"]``; ``None`` when the chain does not start at a name."""
    names: list[str] = []
    while isinstance(node, ast.Attribute):
        names.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    names.append(node.id)
    return names[::-1]


def private_imports(source: str, *, owner: str, packages: set[str]) -> list[str]:
    """Return the places where ``source`` uses a private name of another project package.

    Args:
        source: a module's Python text.
        owner: the top-level package the module belongs to.
        packages: the project's top-level package names.

    Returns:
        One ``"line N: ..."`` per offence (empty when there is none).
    """
    offences: list[tuple[int, str]] = []
    foreign: set[str] = set()  # local names bound to another project package's modules or objects
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = layer_parts(alias.name)
                if parts[0] not in packages or parts[0] == owner:
                    continue
                if any(_is_private(part) for part in parts):
                    offences.append((node.lineno, f"import {alias.name}"))
                foreign.add(alias.asname or parts[0])
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            parts = layer_parts(node.module)
            if node.module == "kneestudy" and any(alias.name in LAYERS for alias in node.names):
                parts = [node.names[0].name]  # ``from kneestudy import gait``: the layer itself
            if parts[0] not in packages or parts[0] == owner:
                continue
            for alias in node.names:
                if any(_is_private(part) for part in parts) or _is_private(alias.name):
                    offences.append((node.lineno, f"from {node.module} import {alias.name}"))
                foreign.add(alias.asname or alias.name)
    # Attribute chains through those names, outermost only (``a.b._c``, not also ``a.b``).
    inner = {id(node.value) for node in ast.walk(tree) if isinstance(node, ast.Attribute)}
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute) or id(node) in inner:
            continue
        chain = _dotted(node)
        if chain and chain[0] in foreign and any(_is_private(part) for part in chain[1:]):
            offences.append((node.lineno, ".".join(chain)))
    return [f"line {line}: {what}" for line, what in sorted(offences)]


def leaf_imports(source: str, *, packages: set[str]) -> list[str]:
    """Return the imports of ``source`` that the leaf may not make (the project, third party).

    Args:
        source: a module's Python text.
        packages: the project's top-level package names (other than the leaf's own).

    Returns:
        One ``"line N: name"`` per import of anything but the standard library, PyYAML and the
        leaf itself.
    """
    offences: list[str] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names = [node.module or ""]
        elif isinstance(node, ast.ImportFrom):
            continue  # relative: inside the leaf
        else:
            continue
        for name in names:
            top = layer_parts(name)[0]
            project = top in packages and top != LEAF
            if project or not (top in LEAF_ALLOWED or top in sys.stdlib_module_names):
                offences.append(f"line {node.lineno}: {name}")
    return offences


def test_the_tree_has_the_packages_the_checks_assume():
    packages = project_packages()
    assert {LEAF, "cohort", "gait", "learning", "protocols", "reports", "kneestudy"} <= packages
    files = list(project_files())
    assert ROOT / "protocols" / "validation.py" in files
    assert not [path for path in files if ".venv" in path.parts]


def test_no_module_imports_a_private_name_of_another_package():
    packages = project_packages()
    offences = []
    known_seen = set()
    for path in project_files():
        found = private_imports(
            path.read_text(encoding="utf-8"), owner=owner_of(path, packages), packages=packages
        )
        for offence in found:
            key = (path.relative_to(ROOT).as_posix(), offence.split(": ", 1)[1])
            if key in KNOWN_PRIVATE_IMPORTS:
                known_seen.add(key)
            else:
                offences.append(f"{key[0]}: {offence}")
    assert offences == []
    assert known_seen == set(KNOWN_PRIVATE_IMPORTS), "remove fixed entries from the known list"


def test_the_leaf_imports_nothing_of_the_project():
    packages = project_packages()
    offences = []
    for path in sorted((ROOT / LEAF).rglob("*.py")):
        found = leaf_imports(path.read_text(encoding="utf-8"), packages=packages)
        offences += [f"{path.relative_to(ROOT)}: {offence}" for offence in found]
    assert offences == []


def test_importing_the_leaf_loads_no_other_package():
    """The namespace package ``kneestudy`` itself is imported with any of its layers (its
    ``__init__`` registers the Gymnasium ids from the leaf); no other module of it is."""
    modules = sorted(f"kneestudy.{LEAF}.{path.stem}" for path in (ROOT / LEAF).glob("[!_]*.py"))
    others = sorted(project_packages() - {LEAF})
    code = (
        f"import sys; import {', '.join(modules)}; "
        "print(sorted({(m.split('.') + [''])[1] if m.startswith('kneestudy.') else m "
        f"for m in sys.modules if m != 'kneestudy'}} & set({others!r})))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    )
    assert out.stdout.strip() == "[]"


EXAMPLE_PACKAGES = {"infra", "cohort", "protocols", "tests"}


def test_private_imports_catches_a_private_name_from_another_package():
    source = "from cohort.validation import _describe, build\n"
    assert private_imports(source, owner="protocols", packages=EXAMPLE_PACKAGES) == [
        "line 1: from cohort.validation import _describe"
    ]


def test_private_imports_catches_private_modules_and_attributes():
    source = (
        "import cohort._internal\n"
        "from cohort._internal import helper\n"
        "import cohort.validation\n"
        "from cohort import validation as checks\n"
        "cohort.validation._line_of('', {})\n"
        "checks._describe(1)\n"
    )
    assert private_imports(source, owner="protocols", packages=EXAMPLE_PACKAGES) == [
        "line 1: import cohort._internal",
        "line 2: from cohort._internal import helper",
        "line 5: cohort.validation._line_of",
        "line 6: checks._describe",
    ]


def test_private_imports_allows_own_package_public_names_dunders_and_third_party():
    source = (
        "from cohort.validation import _describe\n"
        "import numpy as np\n"
        "np._NoValue\n"
        "from infra.messages import describe\n"
        "import protocols\n"
        "protocols.__file__\n"
        "from __future__ import annotations\n"
        "from . import _local\n"
    )
    assert private_imports(source, owner="cohort", packages=EXAMPLE_PACKAGES) == []


def test_leaf_imports_catches_the_project_and_third_party():
    source = (
        "import dataclasses\n"
        "import yaml\n"
        "from infra.errors import InputError\n"
        "from cohort import Subject\n"
        "import numpy\n"
    )
    assert leaf_imports(source, packages=EXAMPLE_PACKAGES) == ["line 4: cohort", "line 5: numpy"]


def test_owner_of_a_test_is_the_package_it_mirrors():
    packages = project_packages()
    assert owner_of(ROOT / "tests" / "cohort" / "test_spec.py", packages) == "cohort"
    assert owner_of(ROOT / "tests" / "test_layers.py", packages) == "tests"
    assert owner_of(ROOT / "protocols" / "kinds" / "x.py", packages) == "protocols"


def module_name(path: Path, root: Path = ROOT) -> str:
    """The name a file imports as: ``gait/walker.py`` → ``kneestudy.gait.walker``,
    ``gait/__init__.py`` → ``kneestudy.gait``, ``kneestudy/cli.py`` → ``kneestudy.cli``."""
    parts = path.relative_to(root).with_suffix("").parts
    parts = parts[:-1] if parts[-1] == "__init__" else parts
    return ".".join(("kneestudy", *parts) if parts[0] in LAYERS else parts)


def imported_modules(source: str, modules: set[str]) -> dict[str, int]:
    """The project modules ``source`` imports, each with the line of its first import.

    Every import statement counts, at any depth (a lazy import inside a function, one under
    ``if TYPE_CHECKING``). ``from pkg import sub`` imports the module ``pkg.sub`` when there is
    one and the package ``pkg`` only for names that are not modules.

    Args:
        source: a module's Python text (absolute imports only: the project uses no other).
        modules: the dotted names of the project's modules.
    """
    found: dict[str, int] = {}
    for node in ast.walk(ast.parse(source)):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            subs = [f"{node.module}.{alias.name}" for alias in node.names]
            names = [sub for sub in subs if sub in modules]
            if len(names) < len(subs):
                names.append(node.module)
        for name in names:
            if name in modules:
                found.setdefault(name, node.lineno)
    return found


def import_graph(root: Path = ROOT) -> dict[str, dict[str, int]]:
    """Each project module's imports of project modules (:func:`imported_modules`); the tests,
    which may import every layer, are left out."""
    packages = project_packages(root) - {"tests"}
    paths = {
        module_name(path, root): path
        for path in project_files(root)
        if path.relative_to(root).parts[0] in packages
    }
    return {
        name: imported_modules(path.read_text(encoding="utf-8"), set(paths))
        for name, path in paths.items()
    }


def import_cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """The import cycles of ``graph``: its strongly connected components of more than one module
    (or a module importing itself), each sorted (scipy's strongly connected components)."""
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import connected_components

    names = sorted(graph)
    index = {name: i for i, name in enumerate(names)}
    rows = [index[a] for a in names for b in graph[a] if b in index]
    cols = [index[b] for a in names for b in graph[a] if b in index]
    matrix = csr_array(([1] * len(rows), (rows, cols)), shape=(len(names), len(names)))
    _, labels = connected_components(matrix, directed=True, connection="strong")
    groups: dict[int, list[str]] = {}
    for name, label in zip(names, labels, strict=True):
        groups.setdefault(int(label), []).append(name)
    return sorted(
        group for group in groups.values() if len(group) > 1 or group[0] in graph[group[0]]
    )


def test_every_package_imports_only_the_layers_below_it():
    assert set(MAY_IMPORT) == project_packages() - {"tests"}
    offences = []
    for module, imports in import_graph().items():
        owner = layer_parts(module)[0]
        for imported, line in imports.items():
            top = layer_parts(imported)[0]
            if top != owner and top not in MAY_IMPORT[owner]:
                offences.append(f"{module} line {line}: imports {imported}")
    assert offences == []


def test_no_project_modules_import_each_other_in_a_cycle():
    graph = import_graph()
    assert "kneestudy.gait.prosthesis" in graph["kneestudy.gait.walker"]
    assert import_cycles(graph) == []


def test_the_cycle_check_finds_a_cycle_hidden_in_a_function(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "a.py").write_text("from pkg.b import x\n")
    (tmp_path / "pkg" / "b.py").write_text("def f():\n    from pkg import a\n")
    (tmp_path / "pkg" / "c.py").write_text("from pkg import b, a\n")
    graph = import_graph(tmp_path)
    assert graph["pkg.c"] == {"pkg.b": 1, "pkg.a": 1}  # submodules, not the package
    assert import_cycles(graph) == [["pkg.a", "pkg.b"]]
