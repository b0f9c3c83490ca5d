"""The house rules, read from the code's own imports (deferred ones inside functions included):
packages import only those below them, no module imports in a circle, no private name crosses a
module, and the longest chain of package imports stays short."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ORDER = ["core", "mesh", "io", "remesh", "height", "preview", "maps", "baking", "batch", "report"]  # bottom up
RANK = {p: i for i, p in enumerate(ORDER)}


def modules():
    """{dotted module name: path} of the library and the CLI."""
    out = {}
    for path in (ROOT / "meshbake").rglob("*.py"):
        rel = path.relative_to(ROOT).with_suffix("").parts
        out[".".join(rel[:-1] if rel[-1] == "__init__" else rel)] = path
    for path in (ROOT / "cli").glob("*.py"):
        out["meshbake_cli" + ("" if path.stem == "__init__" else "." + path.stem)] = path
    return out


MODULES = modules()


def imports(name, path):
    """(imported module, [names taken]) for every import in the module, at any depth."""
    is_pkg = path.name == "__init__.py"
    package = name if is_pkg else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, []
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")
            if node.level:
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            for a in node.names:  # "from pkg import module" names a module
                sub = f"{target}.{a.name}"
                yield (sub, []) if sub in MODULES else (target, [a.name])


def edges():
    out = {}
    for name, path in MODULES.items():
        for target, names in imports(name, path):
            while target and target not in MODULES:
                target = target.rpartition(".")[0]
            if target and target != name:
                out.setdefault(name, {}).setdefault(target, []).extend(names)
    return out


EDGES = edges()


def layer(module):
    parts = module.split(".")
    if parts[0] == "meshbake_cli":
        return len(ORDER) + 1
    return RANK.get(parts[1], -1) if len(parts) > 1 else None  # meshbake/__init__: the API, loads lazily


def test_no_package_imports_one_above_it():
    climbing = [(a, b) for a, targets in EDGES.items() for b in targets
                if layer(a) is not None and layer(b) is not None and layer(b) > layer(a)]
    assert climbing == []


def test_no_module_imports_in_a_circle():
    seen, stack, circles = set(), [], []

    def visit(m):
        if m in stack:
            circles.append(stack[stack.index(m):] + [m])
            return
        if m in seen:
            return
        seen.add(m)
        stack.append(m)
        for n in EDGES.get(m, {}):
            if not (n == "meshbake" or m == "meshbake"):  # the lazy API module is the root, not a layer
                visit(n)
        stack.pop()

    for m in MODULES:
        visit(m)
    assert circles == []


def test_no_private_name_crosses_a_module():
    private = [(a, b, n) for a, targets in EDGES.items() for b, names in targets.items() for n in names
               if n.startswith("_") and not n.startswith("__")]
    assert private == []


def test_the_longest_chain_of_packages_is_short():
    def node(m):
        parts = m.split(".")
        return parts[0] if parts[0] == "meshbake_cli" or len(parts) == 1 else ".".join(parts[:2])

    graph = {}
    for a, targets in EDGES.items():
        for b in targets:
            if node(a) != node(b):
                graph.setdefault(node(a), set()).add(node(b))

    depth = {}

    def longest(n, path=()):
        if n in path:
            pytest.fail(f"packages import in a circle: {' -> '.join(path + (n,))}")
        if n not in depth:
            depth[n] = 1 + max((longest(m, path + (n,)) for m in graph.get(n, ())), default=0)
        return depth[n]

    assert max(longest(n) for n in list(graph)) <= 10


@pytest.mark.parametrize("package", ORDER)
def test_every_package_says_its_concern_and_what_it_may_import(package):
    doc = ast.get_docstring(ast.parse((ROOT / "meshbake" / package / "__init__.py").read_text()))
    assert doc and "import" in doc.lower()
