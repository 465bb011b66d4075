"""documentation/index.html inside the packaged FMU (FMI 2.0 §2.3) covers every variable of
its modelDescription.xml with the same unit, range and start value, and carries the equations
of docs/model.md and the guide of docs/parameterisation.md (generated from them, not copied)."""
from __future__ import annotations

import html
import re
import xml.etree.ElementTree as ET
import zipfile
from html.parser import HTMLParser

import pytest


class _Rows(HTMLParser):
    """Collects <tr id=...> rows as {id: {class or column index: text}}, headings and <pre>."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.rows: dict[str, dict] = {}
        self.headings: list[str] = []
        self.pre: list[str] = []
        self._row = None
        self._cell = None
        self._col = 0
        self._heading = None
        self._in_pre = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "tr" and a.get("id", "").startswith("var-"):
            self._row = self.rows.setdefault(a["id"][4:], {})
            self._col = 0
        elif tag == "td" and self._row is not None:
            self._cell = a.get("class") or str(self._col)
            self._row[self._cell] = ""
            self._col += 1
        elif tag in ("h1", "h2", "h3", "h4"):
            self._heading = ""
        elif tag == "pre":
            self._in_pre = True
            self.pre.append("")

    def handle_endtag(self, tag):
        if tag == "tr":
            self._row = None
        elif tag == "td":
            self._cell = None
        elif tag in ("h1", "h2", "h3", "h4") and self._heading is not None:
            self.headings.append(self._heading.strip())
            self._heading = None
        elif tag == "pre":
            self._in_pre = False

    def handle_data(self, data):
        if self._row is not None and self._cell is not None:
            self._row[self._cell] += data
        if self._heading is not None:
            self._heading += data
        if self._in_pre:
            self.pre[-1] += data


@pytest.fixture(scope="module")
def fmu_files(fmu_path):
    with zipfile.ZipFile(fmu_path) as z:
        return {n: z.read(n) for n in z.namelist()}


@pytest.fixture(scope="module")
def page(fmu_files):
    assert "documentation/index.html" in fmu_files, sorted(fmu_files)
    p = _Rows()
    p.feed(fmu_files["documentation/index.html"].decode("utf-8"))
    return p


def _num(text: str):
    text = text.strip()
    if not text:
        return None
    return float(text.lstrip("> ").split()[0])


def test_every_variable_is_documented_with_its_unit_range_and_start(fmu_files, page):
    root = ET.fromstring(fmu_files["modelDescription.xml"])
    svs = root.find("ModelVariables").findall("ScalarVariable")
    # A variable's unit and range sit on its declared type (FMI 2.0 TypeDefinitions).
    types = {t.get("name"): next(iter(t)) for t in root.find("TypeDefinitions").findall("SimpleType")}
    assert len(svs) > 70
    assert set(page.rows) == {sv.get("name") for sv in svs}, "one row per variable, no more"
    for sv in svs:
        name = sv.get("name")
        row = page.rows[name]
        typ = next(iter(sv))
        declared = types[typ.get("declaredType")]
        attribute = lambda a: typ.get(a) if typ.get(a) is not None else declared.get(a)
        assert row["name"].strip() == name
        assert int(row["vr"]) == int(sv.get("valueReference")), name
        if typ.tag == "Real":
            assert row["unit"].strip() == attribute("unit"), (name, row["unit"], attribute("unit"))
        else:
            assert typ.tag == "Integer" and "Integer" in row["2"], name
        for attr in ("min", "max", "start"):
            want = attribute(attr)
            got = _num(row[attr])
            if want is None:
                assert got is None, f"{name}: {attr} documented as {row[attr]!r} but not in the XML"
            else:
                assert got == float(want), f"{name}: {attr} {row[attr]!r} vs XML {want}"
        desc = " ".join(html.unescape(sv.get("description")).split())
        assert desc in " ".join(row["9"].split()), name


def test_exclusive_minimums_are_marked(page):
    # An exclusive minimum: the XML says min="0", the FMU refuses 0 itself.
    assert page.rows["valve.Cd"]["min"].strip() == "> 0"
    assert page.rows["cylinder.y_start"]["min"].strip() == "0"


def test_the_equations_and_the_guide_come_from_the_markdown(repo_root, fmu_files, page):
    for md in ("model.md", "parameterisation.md"):
        text = (repo_root / "docs" / md).read_text(encoding="utf-8")
        assert fmu_files[f"documentation/{md}"].decode("utf-8") == text
        headings = [re.sub(r"[`*]", "", h[1:].lstrip("#").strip())
                    for h in text.splitlines() if h.startswith("#")]
        assert headings and all(h in page.headings for h in headings), \
            [h for h in headings if h not in page.headings]
        # Every equation line (the Markdown's indented code) is on the page, verbatim.
        code = [ln.strip() for ln in text.splitlines() if ln.startswith("    ") and ln.strip()]
        pre = "\n".join(page.pre)
        missing = [c for c in code if c not in pre]
        assert not missing, missing[:5]
    pre = "\n".join(page.pre)
    assert "w = Q_nom / (C_d · x_max · sqrt(2 Δp_nom / ρ))" in pre
    assert "C_q = C_d · tanh(2 λ / λ_crit)" in pre
    assert "Validity limits" in page.headings
