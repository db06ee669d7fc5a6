"""The import rules of the architecture table, read from the source (every import, at any depth).

`shared/docs/architecture.md` ("Layers and who may import whom" and its Amendments):

- `hushtune` (the shared names and errors) imports nothing of ours;
- `sim` imports numpy, numba, scipy, threadpoolctl, the standard library and `hushtune` (torch only
  in `*/train.py`);
- `services/optimizers` never imports sim, the store, the queue or HTTP;
- `worker` imports `sim` (and `hushtune`) only, of ours: workers hold no database credentials;
- `api` imports `services` and `hushtune` only, of ours, and no SQLAlchemy: it translates;
- nothing imports `services.cli`, the composition root, which alone may import both `api` and
  the services (so no other module outside `api` imports `api`).

Imports inside functions count (a lazy import is still a dependency), and so do imports under
`if TYPE_CHECKING:`. A relative import is resolved against its package.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("hushtune", "sim", "services", "worker", "api", "migrations")
OURS = ("hushtune", "sim", "services", "worker", "api", "migrations", "tests", "benchmarks")
STDLIB = frozenset(sys.stdlib_module_names)
SIM_THIRD_PARTY = ("numpy", "numba", "scipy", "threadpoolctl")  # threadpoolctl: same BLAS bits in any process
QUEUE = ("celery", "redis", "kombu", "worker", "services.executors")
HTTP = ("fastapi", "starlette", "httpx", "requests", "uvicorn", "urllib.request", "http", "api")

# Known exceptions to the rules, each with its reason; the list only shrinks (a stale entry fails).
ALLOWED: frozenset[tuple[str, str]] = frozenset()

#: Offline training scripts (``sim/*/train.py``) may use what the simulator itself never does:
#: torch to fit the surrogates and optuna to search their hyper-parameters.
TRAINING_ONLY = ("torch", "optuna")


def modules() -> Iterator[tuple[str, Path]]:
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            yield ".".join(parts), path


def imports_of(name: str, path: Path) -> set[str]:
    """Every module `name` imports (absolute dotted names), wherever the import statement is."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            out.add(module)
            if is_ours(module):
                # `from services import keys` imports the module services.keys (attributes of a
                # module are dropped again by `real_modules`).
                out.update(f"{module}.{alias.name}" for alias in node.names if alias.name != "*")
    return out


def within(module: str, *prefixes: str) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def is_ours(module: str) -> bool:
    return within(module, *OURS)


def real_modules(imported: set[str]) -> set[str]:
    """Drop `from pkg import name` entries that name an attribute, not a module of ours."""
    known = {n for n, _ in modules()}
    keep = set()
    for m in imported:
        if is_ours(m) and m not in known and m.rpartition(".")[0] in known:
            continue  # an attribute (a function or class) of a known module
        keep.add(m)
    return keep


GRAPH: dict[str, set[str]] = {name: real_modules(imports_of(name, path)) for name, path in modules()}


def violations(rule: str) -> list[tuple[str, str]]:
    found = []
    for mod, imported in sorted(GRAPH.items()):
        for imp in sorted(imported):
            if (mod, imp) not in ALLOWED and breaks(rule, mod, imp):
                found.append((mod, imp))
    return found


def breaks(rule: str, mod: str, imp: str) -> bool:
    top = imp.split(".")[0]
    if rule == "hushtune":
        # The names and the errors import nothing; the array wire format needs numpy, nothing else.
        allowed = ("numpy",) if mod == "hushtune.codec" else ()
        return within(mod, "hushtune") and not (top in STDLIB or top in allowed or within(imp, "hushtune"))
    if rule == "sim":
        if not within(mod, "sim"):
            return False
        if mod.endswith(".train") and top in TRAINING_ONLY:
            return False
        return not (top in STDLIB or top in SIM_THIRD_PARTY or within(imp, "sim", "hushtune"))
    if rule == "optimizers":
        return within(mod, "services.optimizers") and within(
            imp, "sim", "services.store", "sqlalchemy", *QUEUE, *HTTP
        )
    if rule == "worker":
        return within(mod, "worker") and is_ours(imp) and not within(imp, "worker", "sim", "hushtune")
    if rule == "api":
        if not within(mod, "api"):
            return False
        return within(imp, "sqlalchemy") or (is_ours(imp) and not within(imp, "api", "services", "hushtune"))
    if rule == "cli":
        return within(imp, "services.cli") and not within(mod, "services.cli")
    if rule == "composition":
        return within(imp, "api") and not within(mod, "api", "services.cli")
    raise AssertionError(rule)


RULES = ("hushtune", "sim", "optimizers", "worker", "api", "cli", "composition")


@pytest.mark.parametrize("rule", RULES)
def test_import_rule(rule: str) -> None:
    assert violations(rule) == []


def test_the_allow_list_names_only_real_imports() -> None:
    # An entry that no longer occurs is stale: delete it (the list only shrinks).
    stale = sorted((mod, imp) for mod, imp in ALLOWED if imp not in GRAPH.get(mod, set()))
    assert stale == []


def test_the_rules_see_lazy_and_relative_imports(tmp_path: Path) -> None:
    src = tmp_path / "services" / "sub"
    src.mkdir(parents=True)
    (src / "__init__.py").write_text("")
    (src / "mod.py").write_text(
        "from . import sibling\nfrom ..other import thing\n\ndef f():\n    import sqlalchemy\n"
        "    if True:\n        from api.deps import x\n"
    )
    got = imports_of("services.sub.mod", src / "mod.py")
    assert {"services.sub", "services.sub.sibling", "services.other", "sqlalchemy", "api.deps"} <= got
    assert breaks("api", "api.routes.x", "sqlalchemy") and breaks("api", "api.x", "sim.engine")
    assert breaks("composition", "services.studies.results", "api.gains")
    assert not breaks("composition", "services.cli.serve", "api.app")
    assert breaks("cli", "api.app", "services.cli") and not breaks("api", "api.app", "services.store")
