"""The layout the code keeps, measured from the source (every import at any depth, deferred ones too):

- no import cycle between olident's modules, however deep the import sits in a function;
- no module but the command line imports the package root (``olident/__init__`` imports every stage:
  a stage importing it depends on all the others);
- a deferred (function-level) import of an olident module says why it is deferred (start-up time);
- no function longer than 120 lines, none outside the public API with more than 8 parameters;
- docs/architecture.md names every package and plain module of the tree, and nothing that is gone;
- pyproject.toml's import-linter contracts place every package in a layer (``exhaustive``), so a
  new package cannot escape them; CI runs ``lint-imports`` on them.
"""
import ast
import functools
import re
import tomllib
from pathlib import Path

import pytest

from .conftest import ROOT

PKG = ROOT / "olident"
CLI_LAYER = ("olident.cli", "olident.commands", "olident.__main__")
MAX_LINES, MAX_PARAMS = 120, 8
# The public API (docs/api.md): the functions behind olident.* keep their keyword arguments.
PUBLIC = {"olident.identify.fit.fit", "olident.identify.many.fit_many", "olident.model.simulate.simulate",
          "olident.analysis.analyze.analyze", "olident.reporting.build.report", "olident.acquisition.record.record",
          "olident.io.recording.read_signal"}


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def modules(pkg: Path = PKG, root: Path = ROOT) -> dict[str, Path]:
    return {module_name(f, root): f for f in sorted(pkg.rglob("*.py"))}


def parsed(path: Path) -> ast.Module:
    return _parse(path.read_text())


@functools.lru_cache(maxsize=None)
def _parse(text: str) -> ast.Module:   # read-only trees, shared by the tests that walk the package
    return ast.parse(text)


def _resolve(mod: str, is_pkg: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    package = mod.split(".") if is_pkg else mod.split(".")[:-1]
    return ".".join(package[:len(package) - node.level + 1] + ([node.module] if node.module else []))


def imports(mods: dict[str, Path], root_name: str = "olident"):
    """(module, imported module, line, deferred) for every import of the package's own modules.
    ``from olident import rigs`` names the module olident.rigs; ``from olident import __version__`` the
    root itself."""
    out = []
    for mod, f in mods.items():
        tree = parsed(f)
        top = {id(n) for n in tree.body} | {id(n) for n in ast.walk(tree)
                                            if isinstance(n, (ast.Import, ast.ImportFrom)) and _at_top(tree, n)}
        for n in ast.walk(tree):
            names = []
            if isinstance(n, ast.Import):
                names = [a.name for a in n.names]
            elif isinstance(n, ast.ImportFrom):
                base = _resolve(mod, f.name == "__init__.py", n)
                names = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in n.names]
            for name in names:
                if name != root_name and not name.startswith(root_name + "."):
                    continue
                while name not in mods:
                    name = name.rpartition(".")[0]
                if name != mod:
                    out.append((mod, name, n.lineno, id(n) not in top))
    return out


def _at_top(tree, node) -> bool:
    """An import run when the module is (module level, or inside a module-level if/try)."""
    def walk(body):
        for n in body:
            if n is node:
                return True
            if isinstance(n, (ast.If, ast.Try)) and walk(getattr(n, "body", []) + getattr(n, "orelse", [])
                                                         + [h for hd in getattr(n, "handlers", []) for h in hd.body]
                                                         + getattr(n, "finalbody", [])):
                return True
        return False
    return walk(tree.body)


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]
    for start in sorted(edges):
        if start in index:
            continue
        work = [(start, iter(sorted(edges[start])))]
        index[start] = low[start] = counter[0]; counter[0] += 1; stack.append(start); on.add(start)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]; counter[0] += 1; stack.append(w); on.add(w)
                    work.append((w, iter(sorted(edges.get(w, ())))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop(); on.discard(w); comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def graph(mods, root_name="olident") -> dict[str, set[str]]:
    edges = {m: set() for m in mods}
    for mod, name, _, _ in imports(mods, root_name):
        # importing a.b.c runs a/__init__ and a/b/__init__ first: those are edges too, except the
        # importer's own ancestors (already running when it is imported)
        parts = name.split(".")
        for i in range(1, len(parts) + 1):
            target = ".".join(parts[:i])
            if target in mods and target != mod and not mod.startswith(target + "."):
                edges[mod].add(target)
    return edges


def test_no_import_cycle_at_any_depth():
    mods = modules()
    assert len(mods) > 60   # the walk found the package
    assert cycles(graph(mods)) == []


def test_the_cycle_check_sees_a_cycle_hidden_in_a_function(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from pkg.sub import b\n")
    (pkg / "sub" / "b.py").write_text("def f():\n    from ..a import x\n    return x\n")
    (pkg / "c.py").write_text("import pkg.a\n")
    mods = modules(pkg, tmp_path)
    assert cycles(graph(mods, "pkg")) == [["pkg.a", "pkg.sub.b"]]
    (pkg / "sub" / "b.py").write_text("X = 1\n")
    assert cycles(graph(modules(pkg, tmp_path), "pkg")) == []


def test_only_the_command_line_imports_the_package_root():
    bad = [f"{m} (line {line})" for m, name, line, _ in imports(modules()) if name == "olident"
           and not any(m == c or m.startswith(c + ".") for c in CLI_LAYER)]
    assert bad == []


DEFERRED_REASON = re.compile(r"#.*\bstart-up\b")


def test_every_deferred_import_of_olident_says_why():
    # A deferred import hides a dependency from a reader and from import-linter's first glance; the
    # only reason kept is start-up time (the importing module loads quickly without the imported one).
    bad = []
    for mod, name, line, deferred in imports(mods := modules()):
        if deferred:
            lines = mods[mod].read_text().split("\n")
            if not (DEFERRED_REASON.search(lines[line - 1]) or DEFERRED_REASON.search(lines[line - 2])):
                bad.append(f"{mod}:{line} imports {name}")
    assert bad == []


def _functions(mods):
    for mod, f in mods.items():
        tree = ast.parse(f.read_text())
        for node in ast.walk(tree):
            for child in ast.iter_child_nodes(node):
                child._parent = node
        for n in ast.walk(tree):
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
                qual = [n.name]
                p = getattr(n, "_parent", None)
                while p is not None and not isinstance(p, ast.Module):
                    if isinstance(p, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                        qual.insert(0, p.name)
                    p = getattr(p, "_parent", None)
                yield mod, ".".join(qual), n


@functools.lru_cache(maxsize=1)
def package_functions() -> tuple:
    return tuple(_functions(modules()))


def parameters(fn: ast.FunctionDef) -> int:
    a = fn.args
    names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
    if names and names[0] in ("self", "cls"):
        names = names[1:]
    return len(names) + bool(a.vararg) + bool(a.kwarg)


def test_no_function_over_120_lines():
    long = [f"{m}.{q}: {n.end_lineno - n.lineno + 1} lines" for m, q, n in package_functions()
            if n.end_lineno - n.lineno + 1 > MAX_LINES]
    assert long == []


def test_no_more_than_8_parameters_outside_the_public_api():
    many = [f"{m}.{q}: {parameters(n)}" for m, q, n in package_functions()
            if parameters(n) > MAX_PARAMS and f"{m}.{q}" not in PUBLIC]
    assert many == []


def test_the_function_checks_measure_what_they_claim():
    src = "def f(a, b, *c, d=1, **e):\n    pass\nclass K:\n    def m(self, x):\n        return x\n"
    fns = {q: n for _, q, n in _functions({"m": _write(src)})}
    assert parameters(fns["f"]) == 5 and parameters(fns["K.m"]) == 1
    assert fns["f"].end_lineno - fns["f"].lineno + 1 == 2


def _write(src: str) -> Path:
    import tempfile
    p = Path(tempfile.mkdtemp()) / "m.py"
    p.write_text(src)
    return p


def test_the_public_api_exemptions_exist():
    # a renamed public function would otherwise leave a stale exemption behind
    found = {f"{m}.{q}" for m, q, _ in package_functions()}
    assert PUBLIC <= found


def layout_rows() -> dict[str, str]:
    """The ``| `path` | … |`` rows of docs/architecture.md's layout table."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    return {m.group(1): m.group(2) for m in re.finditer(r"^\| (`[^|]+`) \| (.+) \|$", text, re.M)}


def tree_entries() -> set[str]:
    """Every package (``olident/x/``) and plain module (``olident/x.py``) of the tree."""
    out = set()
    for f in PKG.rglob("*.py"):
        rel = f.relative_to(ROOT)
        if f.name == "__init__.py" and f.parent != PKG:   # the root is its __init__.py's row
            out.add(rel.parent.as_posix() + "/")
        elif f.parent == PKG:
            out.add(rel.as_posix())
    return out


def test_the_architecture_page_names_every_package_and_module_there_is():
    rows = layout_rows()
    named = {path for key in rows for path in re.findall(r"`([^`]+)`", key)}
    missing = sorted(e for e in tree_entries() if e not in named)
    gone = sorted(n for n in named if n.startswith("olident/") and not (ROOT / n).exists())
    assert missing == [] and gone == []


def test_each_package_row_names_its_modules():
    # a module added to a package shows up on the page too (the command line's modules are its
    # sub-commands, one each: the row says so once)
    unnamed = []
    for key, holds in layout_rows().items():
        for path in re.findall(r"`([^`]+)`", key):
            folder = ROOT / path
            if not path.startswith("olident/") or not path.endswith("/") or path == "olident/commands/" \
                    or not (folder / "__init__.py").exists():
                continue
            for f in sorted(folder.glob("*.py")):
                if f.name != "__init__.py" and f"`{f.name}`" not in holds:
                    unnamed.append(f.relative_to(ROOT).as_posix())
    assert unnamed == []


def test_the_import_contracts_cover_every_package():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    layers = next(c for c in cfg["contracts"] if c["type"] == "layers")
    assert layers["exhaustive"] is True and layers["containers"] == ["olident"]
    named = {m.strip() for layer in layers["layers"] for m in layer.split("|")}
    top = {p.name for p in PKG.iterdir() if (p / "__init__.py").exists()} | \
          {p.stem for p in PKG.glob("*.py") if p.stem != "__init__"}
    assert top == named
    assert {c["type"] for c in cfg["contracts"]} >= {"layers", "independence"}


def test_lint_imports_keeps_every_contract(monkeypatch):
    # the same check CI runs as `lint-imports`, here so a plain pytest run sees a broken layer too
    from importlinter.cli import lint_imports
    monkeypatch.chdir(ROOT)
    assert lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True) == 0


def test_the_architecture_pictures_the_layers_the_contract_holds():
    # the picture on docs/architecture.md, top to bottom, is pyproject's layers contract
    text = (ROOT / "docs" / "architecture.md").read_text()
    picture = re.search(r"## Layers\n\n```text\n(.*?)```", text, re.S).group(1).split("\n")
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    layers = next(c for c in cfg["contracts"] if c["type"] == "layers")["layers"]
    rows = []
    for layer in layers:
        members = [m.strip() for m in layer.split("|")]
        at = [i for i, line in enumerate(picture)
              if all(re.search(rf"(?<![\w.]){re.escape(m)}(?![\w.])", line[:36])
                     for m in members)]   # the names are drawn on the left
        assert at, f"the layer {layer!r} is not drawn"
        rows.append(at[0])
    assert rows == sorted(rows), "the picture's order is not the contract's"


def test_no_name_in_a_package_hides_one_of_its_modules():
    # `olident.report` the function once hid `olident/report/` the package: `import
    # olident.report.build` failed, and `olident.identify.fit` gave a function where a reader
    # expected the module
    import importlib
    import pkgutil
    hidden = []
    for mod, f in modules().items():
        if f.name != "__init__.py":
            continue
        pkg = importlib.import_module(mod)
        for info in pkgutil.iter_modules(pkg.__path__):
            if info.name == "__main__":   # importing it runs the command line
                continue
            sub = importlib.import_module(f"{mod}.{info.name}")
            if getattr(pkg, info.name) is not sub:
                hidden.append(f"{mod}.{info.name}")
    assert hidden == []
