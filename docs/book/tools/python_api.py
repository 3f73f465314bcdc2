#!/usr/bin/env python3
"""Write (or check) the book's Python API page from the package's sources and type stubs.

The names are each public module's ``__all__`` (``armlab`` and every ``armlab/X.py`` without a
leading underscore); a name imported from another module of the package (``from ._native import
Run``) is documented where it is defined, a ``.py`` file or the hand-written ``_native.pyi`` stubs
that mypy's stubtest holds to the built module. Signatures are the sources' annotations, text is
their docstrings. Only the standard library's ``ast`` is used, so the check needs no build.

    python3 docs/book/tools/python_api.py          # check: exit 1 if the page is stale
    python3 docs/book/tools/python_api.py --write  # rewrite docs/book/src/reference/python.md
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
PACKAGE = ROOT / "python" / "armlab"
PAGE = ROOT / "docs" / "book" / "src" / "reference" / "python.md"
REGENERATE = "python3 docs/book/tools/python_api.py --write"


def parse(module: str) -> ast.Module:
    """The syntax tree of a module of the package, by its file name without suffix."""
    for suffix in (".py", ".pyi"):
        f = PACKAGE / f"{module}{suffix}"
        if f.exists():
            return ast.parse(f.read_text(), str(f))
    raise SystemExit(f"no module {module} in {PACKAGE}")


def names_of(tree: ast.Module) -> list[str]:
    """The module's ``__all__``."""
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "__all__" for t in node.targets):
            return [ast.literal_eval(e) for e in node.value.elts]
    return []


def find(module: str, name: str, seen: int = 0):
    """The definition of `name` as seen from `module`: (module, node)."""
    tree = parse(module)
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and node.name == name:
            return module, node
        if isinstance(node, ast.AnnAssign) and getattr(node.target, "id", "") == name:
            return module, node
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == name for t in node.targets):
            return module, node
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.level == 1 and seen < 5:
            for a in node.names:
                if (a.asname or a.name) == name:
                    return find(node.module or "__init__", a.name, seen + 1)
    if module == "_native" or seen >= 5:
        return module, None
    return find("_native", name, seen + 1)


def doc(text: str | None) -> str:
    """A docstring as Markdown: ``code`` as `code`, doctest and indented lines as text blocks."""
    if not text:
        return ""
    out, block = [], []
    for line in text.splitlines():
        if line.startswith(">>>") or line.startswith("...") or (line.startswith("    ") and block):
            block.append(line)
            continue
        if block:
            out += ["```text", *block, "```"]
            block = []
        out.append(line.replace("``", "`"))
    if block:
        out += ["```text", *block, "```"]
    return "\n".join(out).strip() + "\n\n"


def signature(node: ast.FunctionDef, prefix: str = "") -> str:
    args = ast.unparse(node.args)
    ret = f" -> {ast.unparse(node.returns)}" if node.returns else ""
    return f"def {prefix}{node.name}({args}){ret}"


def is_property(node: ast.FunctionDef) -> bool:
    return any(ast.unparse(d) == "property" for d in node.decorator_list)


def member(node: ast.AST, owner: str) -> str:
    """One public method or property of a class."""
    if isinstance(node, ast.FunctionDef):
        if is_property(node):
            ret = ast.unparse(node.returns) if node.returns else "Any"
            head = f"{owner}.{node.name}: {ret}  (property)"
        else:
            head = signature(node, f"{owner}.")
        return f"```text\n{head}\n```\n\n{doc(ast.get_docstring(node))}"
    if isinstance(node, ast.AnnAssign):
        return f"```text\n{owner}.{ast.unparse(node.target)}: {ast.unparse(node.annotation)}\n```\n\n"
    return ""


def entry(module: str, name: str) -> str:
    where, node = find(module, name)
    out = f"### `{name}`\n\n"
    if node is None:
        return out + "(not found in the sources)\n\n"
    source = f"`python/armlab/{where}{'.pyi' if where == '_native' else '.py'}`"
    if isinstance(node, ast.FunctionDef):
        return out + f"```text\n{signature(node)}\n```\n\n{doc(ast.get_docstring(node))}Defined in {source}.\n\n"
    if isinstance(node, ast.ClassDef):
        bases = ", ".join(ast.unparse(b) for b in node.bases)
        out += f"```text\nclass {name}({bases})\n```\n\n" if bases else f"```text\nclass {name}\n```\n\n"
        out += doc(ast.get_docstring(node)) + f"Defined in {source}.\n\n"
        fields = []
        for m in node.body:
            n = getattr(m, "name", getattr(getattr(m, "target", None), "id", ""))
            if not n or (n.startswith("_") and n not in ("__init__", "__new__")):
                continue
            if isinstance(m, ast.AnnAssign):
                fields.append((n, ast.unparse(m.annotation), ""))
            elif isinstance(m, ast.FunctionDef) and is_property(m):
                ret = ast.unparse(m.returns) if m.returns else "Any"
                fields.append((n, ret, (ast.get_docstring(m) or "").replace("\n", " ")))
            else:
                out += member(m, name)
        if fields:
            out += "| attribute | type | meaning |\n|---|---|---|\n"
            for n, t, d in fields:
                out += f"| `{n}` | `{t}` | {d.replace('|', '/')} |\n".replace("``", "`")
            out += "\n"
        return out
    if isinstance(node, ast.AnnAssign):
        return out + f"```text\n{name}: {ast.unparse(node.annotation)}\n```\n\nDefined in {source}.\n\n"
    value = ast.unparse(node.value)
    return out + f"```text\n{name} = {value}\n```\n\nDefined in {source}.\n\n"


def page() -> str:
    out = (
        "# Python API\n\n"
        "<!-- Generated from python/armlab/*.py and _native.pyi by docs/book/tools/python_api.py: "
        f"do not edit. Regenerate with `{REGENERATE}`. -->\n\n"
        "Every public name of the `armlab` package and its public modules, with the signatures "
        "of the sources (the native module's from its type stubs, which mypy's stubtest checks "
        "against the built module in CI) and their docstrings. The chapter "
        "[From Python](../python.md) shows them at work.\n\n"
    )
    modules = ["__init__"] + sorted(
        f.stem for f in PACKAGE.glob("*.py") if not f.stem.startswith("_")
    )
    for m in modules:
        tree = parse(m)
        title = "armlab" if m == "__init__" else f"armlab.{m}"
        out += f"## `{title}`\n\n" + doc(ast.get_docstring(tree))
        for name in names_of(tree):
            if not name.startswith("_"):
                out += entry(m, name)
    return out.rstrip() + "\n"


def main() -> int:
    text = page()
    if "--write" in sys.argv[1:]:
        PAGE.parent.mkdir(parents=True, exist_ok=True)
        PAGE.write_text(text)
        return 0
    if not PAGE.exists() or PAGE.read_text() != text:
        print(f"{PAGE.relative_to(ROOT)} is stale: run `{REGENERATE}` to regenerate", file=sys.stderr)
        return 1
    print(f"{PAGE.relative_to(ROOT)} is current")
    return 0


if __name__ == "__main__":
    sys.exit(main())
