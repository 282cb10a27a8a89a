"""The package layout's rules, read off the imports of every module (ast, no import run).

core/ imports no stage; robots/ imports only core/; features/ knows no robot; no stage imports
the command line (tacit/); meshcat lives in reconstruction/viewer/ only; and each constraint
kind is one module of features/constraints/ registered by its file alone.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("core", "perception", "features", "robots", "reconstruction", "tacit")


def imports(package: str) -> dict[str, set[str]]:
    """Module path -> the top-level names it imports (absolute imports, anywhere in the file)."""
    out = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        names = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module)
        out[str(path.relative_to(ROOT))] = names
    return out


def offenders(package: str, forbidden) -> list[str]:
    return [
        f"{module} imports {name}"
        for module, names in imports(package).items()
        for name in sorted(names)
        if forbidden(name)
    ]


def top(name: str) -> str:
    """The stage a module name belongs to: ``tacit.features.io`` -> ``features``, ``tacit`` and
    ``tacit.cli`` -> ``tacit``, anything else its top-level name."""
    parts = name.split(".")
    if parts[0] == "tacit" and len(parts) > 1 and parts[1] in STAGES:
        return parts[1]
    return parts[0]


@pytest.mark.parametrize(
    "package,allowed",
    [
        ("core", {"core"}),
        ("robots", {"core", "robots"}),
        ("features", {"core", "features", "perception"}),
        ("perception", {"core", "perception", "features"}),
        ("reconstruction", {"core", "features", "robots", "reconstruction", "perception"}),
    ],
)
def test_dependency_directions(package, allowed):
    bad = offenders(package, lambda n: top(n) in STAGES and top(n) not in allowed)
    assert not bad, bad


def test_no_bare_stage_imports():
    """Every stage is imported as ``tacit.<stage>``: a bare ``core`` or ``features`` would load a
    second copy of the module (two ``InputError`` classes) and clash with a user's own modules."""
    bare = set(STAGES) - {"tacit"}
    bad = [
        line
        for package in (*STAGES, "tests", "benchmarks")
        for line in offenders(package, lambda n: n.split(".")[0] in bare)
    ]
    assert not bad, bad


def test_meshcat_only_in_the_viewer():
    bad = [
        line
        for package in ("core", "perception", "features", "robots", "reconstruction", "tacit")
        for line in offenders(package, lambda n: top(n) == "meshcat")
        if not line.startswith("reconstruction/viewer/")
    ]
    assert not bad, bad


def test_a_constraint_kind_is_one_module():
    """Every module of features/constraints/ but base, knots and anchor is exactly one kind,
    registered by being there; nothing else in the code base lists the kinds."""
    from tacit.features.constraints import KINDS

    folder = ROOT / "features" / "constraints"
    modules = {p.stem for p in folder.glob("*.py")} - {"__init__", "base", "knots", "anchor"}
    assert {cls.__module__.rsplit(".", 1)[1] for cls in KINDS.values()} == modules
    assert set(KINDS) == modules  # the file is named after its kind
    for name, cls in KINDS.items():
        assert cls.kind == name and cls.feature and cls.SCHEMA, name
        for hook in ("from_feature", "rows", "judge"):
            assert hook in vars(cls), f"{name} does not define {hook}"


def _string_lists(path: Path, names: set[str]) -> list[str]:
    """Per-kind tables in ``path`` (literal dicts keyed by three or more of ``names``, tuples,
    lists or sets of five or more) and branches over kinds (a kind compared with two or more of
    ``names`` in one file: an if/elif chain). A task's few relevant kinds are data, and picking
    the features of one kind is a use of that kind, not a list of the kinds."""
    out, compared = [], set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        items, least = [], 5
        if isinstance(node, ast.Tuple | ast.List | ast.Set):
            items = node.elts
        elif isinstance(node, ast.Dict):
            items, least = [k for k in node.keys if k is not None], 3
        found = {i.value for i in items if isinstance(i, ast.Constant) and i.value in names}
        if len(found) >= least:
            out.append(f"{path.relative_to(ROOT)}:{node.lineno} lists {sorted(found)}")
        if isinstance(node, ast.Compare) and "kind" in ast.unparse(node.left):
            compared |= {
                c.value
                for c in node.comparators
                if isinstance(c, ast.Constant) and c.value in names
            }
    if len(compared) >= 2:
        out.append(f"{path.relative_to(ROOT)} branches on the kinds {sorted(compared)}")
    return out


def test_a_feature_kind_is_one_module():
    """Every module of features/kinds/ is exactly one feature kind, named after its file and
    registered by being there, with its settings (a kind that has its own defines them there,
    the one other class of its module); no other module of the code base lists the feature
    kinds or branches on them (they read the registry, ``features.kind``)."""
    from tacit.features.kind import FeatureKind, registry

    folder = ROOT / "features" / "kinds"
    kinds = registry()
    modules = {p.stem for p in folder.glob("*.py")} - {"__init__"}
    assert set(kinds) == modules
    for name, k in kinds.items():
        module = type(k).__module__
        assert module == f"tacit.features.kinds.{name}", (name, module)
        assert k.kind == name and "detect" in dir(type(k)) and "truth" in dir(type(k)), name
        own = {
            node.name
            for node in ast.parse((folder / f"{name}.py").read_text(encoding="utf-8")).body
            if isinstance(node, ast.ClassDef)
        }
        settings = k.SETTINGS if k.SETTINGS and k.SETTINGS.__module__ == module else None
        assert own == {type(k).__name__} | ({settings.__name__} if settings else set()), own
        assert issubclass(type(k), FeatureKind)
    bad = [
        line
        for package in ("core", "perception", "features", "robots", "reconstruction", "tacit")
        for path in sorted((ROOT / package).rglob("*.py"))
        if folder not in path.parents and "constraints" not in path.parts  # constraint kinds
        for line in _string_lists(path, set(kinds))
    ]
    assert not bad, bad
