"""The documentation site builds with warnings as errors, and its parameter tables are the live declarations."""

import html
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest

import codes

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


class _Tables(HTMLParser):
    """Rows of the tables in each generated code section: {section id: [[cell text, ...], ...]}."""

    def __init__(self):
        super().__init__()
        self.rows: dict[str, list[list[str]]] = {}
        self._section = None
        self._row = self._cell = None

    def handle_starttag(self, tag, attrs):
        ident = dict(attrs).get("id") or ""
        if tag == "section" and ident.startswith("code-"):
            self._section = ident
            self.rows[ident] = []
        elif tag == "tr" and self._section:
            self._row = []
        elif tag == "td" and self._row is not None:
            self._cell = []

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row:
            self.rows[self._section].append(self._row)
            self._row = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(DOCS), str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f"{' '.join(cmd)} failed:\n{proc.stdout}\n{proc.stderr}"
    return out


def _parameter_rows(site) -> dict[str, list[list[str]]]:
    parser = _Tables()
    parser.feed((site / "codes.html").read_text(encoding="utf-8"))
    return parser.rows


def test_docs_build_without_warnings_and_have_every_page(site):
    pages = {p.relative_to(DOCS).with_suffix(".html") for p in DOCS.rglob("*.md") if "_build" not in p.parts}
    assert pages and all((site / p).is_file() for p in pages)
    text = html.unescape(re.sub(r"<[^>]+>", "", (site / "getting_started.html").read_text(encoding="utf-8")))
    commands = [line for line in (ROOT / "README.md").read_text(encoding="utf-8").splitlines() if line.startswith("python3 -m venv")]
    assert len(commands) == 2 and all(c in text for c in commands)  # the README's two commands, included


@pytest.mark.parametrize(("code", "name"), [("sph", "cfl"), ("tree", "theta")])
def test_parameter_row_shows_the_declared_default(site, code, name):
    declared = {p.name: p for p in codes.get(code).declared_parameters}[name]
    rows = {row[0]: row for row in _parameter_rows(site)[f"code-{code}"]}
    assert rows[name][1] == repr(declared.default)
    assert rows[name][3].startswith(declared.doc)


def test_every_registered_code_has_its_parameter_table(site):
    rows = _parameter_rows(site)
    for name, cls in codes.available().items():
        assert [row[0] for row in rows[f"code-{name}"]] == [p.name for p in cls.declared_parameters], name
