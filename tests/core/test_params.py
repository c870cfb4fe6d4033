"""The run's parameters: the README's table says each one's default, as Params declares it."""
from __future__ import annotations

import dataclasses
import re
from pathlib import Path

from ctroad.params import Params

README = Path(__file__).resolve().parents[2] / "README.md"


def test_the_readmes_values_are_the_declared_defaults():
    table = README.read_text().split("| parameter | value | why |", 1)[1].split("\n\n", 1)[0]
    fields = {f.name: f.default for f in dataclasses.fields(Params)}
    rows = {m.group(1): float(m.group(2)) for m in re.finditer(r"^\| `(\w+)` \| ([\d.]+)", table, re.M)
            if m.group(1) in fields}
    assert len(rows) >= 8, rows
    for name, value in rows.items():
        assert value == fields[name], name
