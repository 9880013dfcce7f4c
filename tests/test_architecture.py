"""The layout is the architecture: packages in layers that import downwards only, no cycles.

Every package is a folder at the top of the tree mapped into the one import namespace
``sprayboom`` (pyproject.toml's ``[tool.setuptools.package-dir]``: ``sprayboom.common`` is
``common/``); the folder ``sprayboom/`` is the namespace's root and the top layer. Every
module's AST is walked, imports inside functions included, and each ``import`` or ``from ...
import`` of one of the project's packages becomes an edge between packages.
"""

from __future__ import annotations

import ast
import functools
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NAMESPACE = "sprayboom"

#: Bottom to top. A package may import its own modules and those of lower layers only.
LAYERS = (
    ("sprayboom.common",),
    ("sprayboom.fmubuild", "sprayboom.cosim"),
    ("sprayboom.models", "sprayboom.plant"),
    ("sprayboom.identification",),
    ("sprayboom.controller",),
    ("sprayboom.studies",),
    ("sprayboom.reporting",),
    ("sprayboom",),  # the root: the command line, the main job, the Python API (sprayboom.cli, sprayboom.api, ...)
    ("build_fmu",),  # the script: python build_fmu.py is sprayboom.build_command
)
PACKAGES = {name: level for level, names in enumerate(LAYERS) for name in names}
#: Folders where Python of the project lives outside the packages; they import only sprayboom.*.
SCRIPT_FOLDERS = ("tests", "benchmarks", "tools")


def package_dirs() -> dict[str, Path]:
    """Package -> its folder, as pyproject.toml maps them (the data-only fmu_src/ left out)."""
    table = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    mapping = table["tool"]["setuptools"]["package-dir"]
    return {name: ROOT / folder for name, folder in mapping.items() if (ROOT / folder / "__init__.py").is_file()}


def project_modules() -> dict[str, list[Path]]:
    """Package name -> its Python files (the script build_fmu.py counts as a package)."""
    folders = package_dirs()
    out: dict[str, list[Path]] = {}
    for name in PACKAGES:
        if name in folders:
            out[name] = sorted(folders[name].rglob("*.py"))
        else:
            out[name] = [ROOT / f"{name}.py"]
    return out


def package_of(module: str) -> str | None:
    """The layer package a dotted module name belongs to (the longest match), or None."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        if ".".join(parts[:n]) in PACKAGES:
            return ".".join(parts[:n])
    return None


def imports(path: Path) -> list[tuple[str, int]]:
    """(imported module, line) of every absolute import in the file, nested ones included."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            # from sprayboom import cli: the module sprayboom.cli, if it is one
            found += [(f"{node.module}.{alias.name}", node.lineno) if node.module == NAMESPACE
                      else (node.module, node.lineno) for alias in node.names]
    return found


def imported_packages(path: Path) -> set[tuple[str, int]]:
    """(project package, line) of every import in the file, nested ones included."""
    return {(package, line) for module, line in imports(path) if (package := package_of(module)) is not None}


def package_graph() -> dict[str, dict[str, list[str]]]:
    """package -> imported package -> places ("file:line")."""
    graph: dict[str, dict[str, list[str]]] = {name: {} for name in PACKAGES}
    for package, files in project_modules().items():
        for path in files:
            for target, line in imported_packages(path):
                if target != package:
                    graph[package].setdefault(target, []).append(f"{path.relative_to(ROOT)}:{line}")
    return graph


def find_cycle(graph: dict[str, dict[str, list[str]]]) -> list[str] | None:
    """A cycle of packages, or None (depth-first search)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in graph[node]:
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        stack.pop()
        state[node] = 2
        return None

    for start in graph:
        if start not in state:
            cycle = visit(start)
            if cycle:
                return cycle
    return None


def test_every_package_is_in_a_layer_and_mapped_into_the_namespace():
    folders = {p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file() and p.name not in SCRIPT_FOLDERS}
    mapped = {path.name: name for name, path in package_dirs().items()}
    assert folders <= set(mapped), f"packages not mapped into the namespace: {sorted(folders - set(mapped))}"
    assert all(name == NAMESPACE or name == f"{NAMESPACE}.{folder}" for folder, name in mapped.items()), mapped
    layered = set(PACKAGES) - {"build_fmu"}
    assert set(mapped.values()) == layered, f"mapped but without a layer, or the reverse: {set(mapped.values()) ^ layered}"


def test_no_import_cycle_between_packages():
    cycle = find_cycle(package_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_packages_import_downwards_only():
    wrong = []
    for package, targets in package_graph().items():
        for target, places in targets.items():
            if PACKAGES[target] >= PACKAGES[package]:
                wrong.append(f"{package} (layer {PACKAGES[package]}) imports {target} (layer {PACKAGES[target]}) "
                             f"at {', '.join(places)}")
    assert not wrong, "\n".join(wrong)


def test_the_project_is_imported_under_sprayboom_only():
    """A folder's own name (``common``, ``plant``) is importable from the top of the tree, but it
    is not what is installed: every import of the project, in the packages, the scripts, the
    tests and the benchmarks, goes through the namespace."""
    bare = {path.name for path in package_dirs().values()} - {NAMESPACE}
    files = [p for paths in project_modules().values() for p in paths]
    files += [p for folder in SCRIPT_FOLDERS for p in sorted((ROOT / folder).rglob("*.py"))]
    wrong = [f"{path.relative_to(ROOT)}:{line}: {module}" for path in files for module, line in imports(path)
             if module.split(".")[0] in bare]
    assert not wrong, "imports outside the sprayboom namespace:\n" + "\n".join(wrong)


def test_a_lower_layer_loads_nothing_above_it_through_the_root_package():
    """Importing sprayboom.common runs sprayboom/__init__.py first: it must stay light, so that
    what a lower layer imports brings in no upper layer (and import sprayboom costs nothing)."""
    code = ("import sys, sprayboom.common.errors; import sprayboom; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('sprayboom', 'numpy')))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT / "tests",
                          check=True)
    assert eval(done.stdout) == ["sprayboom", "sprayboom.common", "sprayboom.common.errors"]


def test_the_checks_themselves_can_fail(tmp_path):
    """A nested import closing a loop is found, and a bare folder name is seen as one."""
    module = tmp_path / "m.py"
    module.write_text("import sprayboom.common.errors\nfrom sprayboom import cli\n\n"
                      "def f():\n    from sprayboom.cli import main\n    from plant.rig import x\n    return main\n")
    assert {("sprayboom.common", 1), ("sprayboom", 2), ("sprayboom", 5)} == imported_packages(module)
    assert ("plant.rig", 6) in imports(module)
    graph = {"sprayboom.common": {"sprayboom": ["m.py:5"]}, "sprayboom": {"sprayboom.common": ["cli.py:1"]}}
    assert find_cycle(graph) == ["sprayboom.common", "sprayboom", "sprayboom.common"]


@pytest.mark.parametrize("package", sorted(package_dirs()))
def test_each_package_says_what_lives_there(package):
    doc = ast.get_docstring(ast.parse((package_dirs()[package] / "__init__.py").read_text()))
    assert doc and len(doc) > 40, f"{package_dirs()[package].name}/__init__.py needs a docstring saying what lives there"


def test_the_readme_layout_table_matches_the_tree():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Layout", 1)[1].split("\n## ", 1)[0]
    listed = set()
    for line in section.splitlines():
        if line.startswith("| `"):
            for cell in line.split("|")[1].split(","):
                listed.add(cell.strip().strip("`").rstrip("/").split("/<")[0])
    for path in listed:
        assert (ROOT / path).exists(), f"README layout lists {path}, which does not exist"
    folders = {p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file()} | {"fmu_src/common", "benchmarks",
                                                                                   "docs", "build_fmu.py"}
    assert folders <= listed, f"missing from the README layout table: {sorted(folders - listed)}"


@functools.lru_cache(maxsize=None)
def _renamer():
    """tools/rename_to_namespace.py (a script, not a package), loaded once from its file."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("rename_to_namespace", ROOT / "tools" / "rename_to_namespace.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_no_file_names_a_module_outside_the_namespace():
    """Docstrings, comments, strings and the README name modules as sprayboom.x too: the rename
    script finds nothing left to rename (after a merge it lists what came in with old names)."""
    tool = _renamer()
    renamer, rename = tool.Renamer(), []
    for path in tool.tracked_files():   # but the script and this test
        if path.is_file():
            new = renamer.file(path)
            if new is not None and new != path.read_text(encoding="utf-8"):
                rename.append(str(path.relative_to(ROOT)))
    assert not rename, f"old module names in {rename}: run python tools/rename_to_namespace.py"


def test_the_rename_touches_imports_and_module_names_only():
    renamer = _renamer().Renamer()
    source = ('"""See :mod:`studies.campaign` and :func:`cosim.master.simulate_system`; python -m models.tracks."""\n'
              "from plant.rig import run_experiment\n"
              "import common.errors\n"
              "from sprayboom.plant import rig\n"
              "p = plant.parameters  # an attribute; in a comment common.errors is the module\n"
              "text = f\"{plant.parameters} and plant.simulate\"\n"
              "raise ValueError(p) from common\n")
    assert renamer.python(source) == (
        '"""See :mod:`sprayboom.studies.campaign` and :func:`sprayboom.cosim.master.simulate_system`; '
        'python -m sprayboom.models.tracks."""\n'
        "from sprayboom.plant.rig import run_experiment\n"
        "import sprayboom.common.errors\n"
        "from sprayboom.plant import rig\n"
        "p = plant.parameters  # an attribute; in a comment sprayboom.common.errors is the module\n"
        "text = f\"{plant.parameters} and sprayboom.plant.simulate\"\n"
        "raise ValueError(p) from common\n")
    assert renamer.python(renamer.python(source)) == renamer.python(source)  # idempotent
