"""docs/suppressor.md lists every parameter of the node as the code declares it."""

from pathlib import Path

from suppressor_node.node import PARAMS

DOC = Path(__file__).resolve().parents[2] / "docs" / "suppressor.md"


def test_the_parameter_table_matches_the_declared_parameters():
    rows = {
        line.split("|")[1].strip().strip("`"): line
        for line in DOC.read_text().splitlines()
        if line.startswith("| `")
    }
    for p in PARAMS:
        assert p.name in rows, f"docs/suppressor.md has no row for {p.name}"
        row = rows[p.name]
        default = (
            "unset"
            if hasattr(p.default, "name")
            else str(p.default).lower()
            if isinstance(p.default, bool)
            else str(p.default)
        )
        assert f"`{default}`" in row and p.description in row, f"row of {p.name} differs from the code: {row}"
        assert ("start-up" if p.read_only else "runtime") in row
