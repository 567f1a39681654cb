"""The layering rules, checked on the real import graph of the package's source.

- Only ``olident.cli`` and ``olident.commands`` may import ``olident.cli`` / ``olident.commands``:
  the library must be usable without the command line (and a report → cli import once made a cycle).
- Nothing in the repository refers to documents outside it.
"""
import ast
from pathlib import Path

import pytest

from .conftest import ROOT

PKG = ROOT / "olident"
CLI_LAYER = ("olident.cli", "olident.commands", "olident.__main__")  # __main__: `python -m olident`


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imported_modules(source: str, module: str, is_package: bool = False) -> set[str]:
    """Every module an ``import`` / ``from … import`` in ``source`` names, resolved to absolute names
    (``from .. import cli`` inside ``olident.reporting.build`` is ``olident.cli``)."""
    out = set()
    package = module.split(".") if is_package else module.split(".")[:-1]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            out.add(prefix)
            out.update(f"{prefix}.{a.name}" for a in node.names)  # `from olident import cli`
    return out


def in_cli_layer(name: str) -> bool:
    return any(name == m or name.startswith(m + ".") for m in CLI_LAYER)


def violations(files) -> list[str]:
    bad = []
    for f in files:
        mod = module_name(f)
        if in_cli_layer(mod):
            continue
        for imp in imported_modules(f.read_text(), mod, f.name == "__init__.py"):
            if in_cli_layer(imp):
                bad.append(f"{mod} imports {imp}")
    return bad


def test_no_library_module_imports_the_command_line():
    files = sorted(PKG.rglob("*.py"))
    assert len(files) > 30  # the walk found the package
    assert violations(files) == []


def test_the_check_catches_a_reintroduced_report_to_cli_import(tmp_path, monkeypatch):
    # the rule would fail on the import that once made cli → commands.report → report.build → cli
    src = (PKG / "reporting" / "build.py").read_text()
    for line in ("from ..cli import fit_one", "from .. import cli", "import olident.commands.fit"):
        assert "olident.cli" in " ".join(imported_modules(line, "olident.reporting.build")) or \
            "olident.commands" in " ".join(imported_modules(line, "olident.reporting.build"))
        fake = tmp_path / "olident" / "reporting" / "build.py"
        fake.parent.mkdir(parents=True, exist_ok=True)
        fake.write_text(src + "\n" + line + "\n")
        monkeypatch.setattr("tests.test_architecture.ROOT", tmp_path)
        assert violations([fake]) and "olident.reporting.build imports olident." in violations([fake])[0]
        monkeypatch.undo()


def test_relative_imports_resolve_from_packages_and_modules():
    assert "olident.errors" in imported_modules("from .errors import X", "olident", is_package=True)
    assert "olident.errors" in imported_modules("from ..errors import X", "olident.identify.pipeline")
    assert "olident.commands.fit" in imported_modules("from .commands import fit", "olident", is_package=True)


TEXT = ("*.py", "*.md", "*.toml", "*.yml", "*.cfg", "*.txt", "*.ipynb")


# spelled in pieces, so this file does not itself name what it looks for
OUTSIDE = ["/".join(("..", "shared")), "MODEL" + ".md", "HARDWARE" + ".md", "ARCHITECTURE" + ".md"]


@pytest.mark.parametrize("needle", OUTSIDE)
def test_nothing_refers_outside_the_repository(needle):
    hits = []
    for pattern in TEXT:
        for f in ROOT.rglob(pattern):
            rel = f.relative_to(ROOT)
            if rel.parts[0] in (".venv", ".git", "build", "site") or "egg-info" in rel.parts[0]:
                continue
            if needle in f.read_text(errors="replace"):
                hits.append(str(rel))
    assert hits == []


def test_no_issue_numbers_in_code_or_docs():
    # the repository explains itself; a tracker's numbering means nothing to a user of it
    import re
    pat = re.compile(r"\bissue #?\d+", re.IGNORECASE)
    hits = []
    for pattern in TEXT:
        for f in ROOT.rglob(pattern):
            rel = f.relative_to(ROOT)
            if rel.parts[0] in (".venv", ".git", "build", "site") or "egg-info" in rel.parts[0]:
                continue
            if pat.search(f.read_text(errors="replace")):
                hits.append(str(rel))
    assert hits == []
