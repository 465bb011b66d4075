"""Shared fixtures for the Python-side tests of the ServoCylinder FMU.

The FMU under test is ``$SERVO_FMU`` if that is set, else
``<repo>/target/fmu/ServoCylinder.fmu`` where ``<repo>`` is found from this file's own
location (``<repo>/tests/python/conftest.py``), so the suite works in any clone.  Build it
with ``cargo fmu`` in the repository root.  A missing FMU is a test *failure*, not a skip:
a suite that silently skips when the artefact is absent would pass in a broken CI.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_FMU = REPO_ROOT / "target" / "fmu" / "ServoCylinder.fmu"


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def fmu_path() -> str:
    env = os.environ.get("SERVO_FMU")
    path = Path(env).expanduser() if env else DEFAULT_FMU
    if not path.is_file():
        origin = "the SERVO_FMU environment variable" if env else "the default location"
        pytest.fail(
            f"ServoCylinder FMU not found at {path} (taken from {origin}). Build it with "
            f"`cargo fmu` in {REPO_ROOT}, or point SERVO_FMU at an existing .fmu file.",
            pytrace=False,
        )
    return str(path.resolve())


@pytest.fixture(scope="session")
def model_description(fmu_path):
    """fmpy's reading, each variable with its declared type's unit, range and nominal."""
    from fmpy import read_model_description
    from declared import resolve_declared_types

    return resolve_declared_types(read_model_description(fmu_path))


@pytest.fixture(scope="session")
def unzipdir(fmu_path):
    """The FMU extracted once per session (for direct FMU2Slave use)."""
    from fmpy import extract

    d = extract(fmu_path)
    yield d
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture(scope="session")
def vr(model_description) -> dict[str, int]:
    return {v.name: v.valueReference for v in model_description.modelVariables}


# ----------------------------------------------------------------------------- event log
_EVENT_LINE = re.compile(r"^t = ([-+0-9.eE]+) s: (.*)$")
_PISTON = re.compile(r"piston (\w+) -> (\w+)")

#: FMU piston mode names (src/components/piston.rs) -> reference_model mode names.
PISTON_MODE_NAMES = {
    "SlidingPos": "sliding+",
    "SlidingNeg": "sliding-",
    "Stuck": "stuck",
    "AtRetracted": "at retracted stop",
    "AtExtended": "at extended stop",
}


def _decode(s) -> str:
    return s.decode("utf-8", "replace") if isinstance(s, bytes) else str(s)


@pytest.fixture(scope="session")
def simulate_logged(fmu_path):
    """``simulate_logged(**simulate_fmu_kwargs) -> (result, piston_events, messages)``.

    Runs ``fmpy.simulate_fmu`` with debug logging on and collects the FMU's ``logEvents``
    lines ("t = 0.002276190 s: piston SlidingNeg -> SlidingPos (...)", time printed with
    9 decimals, i.e. 1 ns resolution).  ``piston_events`` is a list of
    ``(t, from_mode, to_mode)`` with the modes translated to reference_model's names;
    ``messages`` is every ``(status, category, message)`` the FMU logged.
    """
    import fmpy

    def run(**kwargs):
        messages: list[tuple[int, str, str]] = []

        def logger(_env, _instance, status, category, message):
            messages.append((int(status), _decode(category), _decode(message)))

        result = fmpy.simulate_fmu(fmu_path, debug_logging=True, logger=logger, **kwargs)
        events = []
        for status, category, message in messages:
            if category != "logEvents":
                continue
            m = _EVENT_LINE.match(message)
            assert m, f"unparsable event log line: {message!r}"
            p = _PISTON.search(m.group(2))
            if p:
                events.append((float(m.group(1)), PISTON_MODE_NAMES[p.group(1)],
                               PISTON_MODE_NAMES[p.group(2)]))
        return result, events, messages

    return run


def reference_piston_events(ref: dict) -> list[tuple[float, str, str]]:
    """reference_model's event list -> [(t, from_mode, to_mode)] for the piston only.

    Its descriptions read "piston: sliding- -> v=0 -> sliding+",
    "piston: stuck -> sliding- (|F_app| > F_s)",
    "piston: sliding+ -> impact at extended stop -> at extended stop".
    """
    out = []
    for t, desc in ref["events"]:
        if not desc.startswith("piston: "):
            continue
        parts = [p.strip() for p in desc[len("piston: "):].split("->")]
        to = re.sub(r"\s*\(.*\)$", "", parts[-1])
        out.append((float(t), parts[0], to))
    return out


@pytest.fixture(scope="session")
def ref_piston_events():
    return reference_piston_events

