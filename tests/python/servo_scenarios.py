"""The shipped scenarios (scenarios/*.toml) as start values, for the tests and the benchmarks:
one source for the closed-loop position servo's parameters instead of copies."""
from __future__ import annotations

import pathlib
import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _enum_items() -> dict[str, list[str]]:
    """Enumeration parameter name -> its items in order (value 1, 2, ...), as declared."""
    from declared import enum_items

    return enum_items()


def start_values(name: str) -> dict[str, float | int]:
    """The scenario's parameters (enumeration items as their numbers) and constant inputs."""
    s = tomllib.loads((ROOT / "scenarios" / f"{name}.toml").read_text(encoding="utf-8"))
    items = _enum_items()
    out: dict[str, float | int] = {}
    for k, v in s.get("parameters", {}).items():
        out[k] = items[k].index(v) + 1 if isinstance(v, str) else v
    out.update({k: v for k, v in s.get("inputs", {}).items() if not isinstance(v, dict)})
    return out
