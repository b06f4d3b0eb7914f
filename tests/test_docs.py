"""docs/architecture.md and the README's layout section match the tree."""

import re

from tests.helpers import ROOT

DOC = (ROOT / "docs" / "architecture.md").read_text()


def _rows():
    """(path, text) of the "who owns what" table."""
    return re.findall(r"^\| `([^`]+)` \| (.*) \|$", DOC, re.M)


def _folder(name):
    base = ROOT / "apps" if name.startswith("apps/") else ROOT / "pcseg"
    return base / name.removeprefix("apps/").removeprefix("pcseg/")


def test_every_path_in_the_table_exists():
    for name, _ in _rows():
        assert _folder(name).exists(), name


def test_every_module_is_named_in_its_package_row():
    rows = dict(_rows())
    missing = []
    for name, text in rows.items():
        if not name.endswith("/"):
            continue
        named = set(re.findall(r"`([a-z_0-9]+)[/`]", text))
        for child in sorted(_folder(name).iterdir()):
            stem = child.stem if child.suffix == ".py" else child.name
            if stem.startswith("_") or not (child.suffix == ".py" or
                                            (child / "__init__.py").exists()):
                continue
            if f"{name}{stem}/" in rows or f"{name}{stem}.py" in rows:
                continue  # a row of its own
            if stem not in named:
                missing.append(f"{name}{stem}")
    assert not missing, missing


def test_every_subpackage_is_in_the_doc_and_the_readme():
    readme = (ROOT / "README.md").read_text()
    layout = readme[readme.index("## Layout"):]
    for init in (ROOT / "pcseg").glob("*/__init__.py"):
        name = init.parent.name
        assert f"`{name}/" in DOC, name
        assert f"  {name}/" in layout, name
    for path in (ROOT / "pcseg").glob("*.py"):
        if not path.name.startswith("_"):
            assert f"`pcseg/{path.name}`" in DOC, path.name
