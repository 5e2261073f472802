"""Sphinx directives that build fastbridge pages from the code itself, at build time.

``code-parameters``
    One section per registered code (``codes.available``), grouped by kind, each
    with a table of its ``declared_parameters``: name, default, unit (dimension)
    and doc. Nothing is retyped, so a new code or parameter appears by itself.

``source-files``
    Every file matching a glob (relative to the page, like ``literalinclude``)
    as a section holding the file's text; an example added to the directory
    appears without editing any page.
"""

from __future__ import annotations

import glob
import inspect
from pathlib import Path

from docutils import nodes
from sphinx.util.docutils import SphinxDirective

import codes
from codes.interface import GravityCode, HydroCode, Parameter
from codes.units import dim_name, nbody_unit

KINDS = (("Gravity codes", GravityCode), ("Hydro codes", HydroCode))
COLUMNS = ("name", "default", "unit (dimension)", "doc")


def _section(document: nodes.document, ident: str, title: str) -> nodes.section:
    section = nodes.section(ids=[ident], names=[nodes.fully_normalize_name(title)])
    section += nodes.title(title, title)
    document.note_implicit_target(section, section)
    return section


def _cell(content: nodes.Node | str) -> nodes.entry:
    para = nodes.paragraph()
    para += nodes.Text(content) if isinstance(content, str) else content
    return nodes.entry("", para)


def _table(rows: list[list[nodes.Node | str]]) -> nodes.table:
    tgroup = nodes.tgroup(cols=len(COLUMNS))
    tgroup.extend(nodes.colspec(colwidth=w) for w in (2, 2, 3, 8))
    tgroup += nodes.thead("", nodes.row("", *(_cell(c) for c in COLUMNS)))
    tgroup += nodes.tbody("", *(nodes.row("", *(_cell(c) for c in r)) for r in rows))
    return nodes.table("", tgroup)


def _parameter_row(p: Parameter) -> list[nodes.Node | str]:
    """The table row of one declared parameter (the default as Python writes it)."""
    unit = f"{nbody_unit(p.dim).to_string()} ({dim_name(p.dim)})" if p.dim is not None else "—"
    doc = p.doc if p.choices is None else f"{p.doc}; one of {', '.join(map(str, p.choices))}"
    return [nodes.literal(text=p.name), nodes.literal(text=repr(p.default)), unit, doc]


class CodeParameters(SphinxDirective):
    """Sections and parameter tables of every registered code."""

    def run(self) -> list[nodes.Node]:
        registered = codes.available()
        groups = [(title, codes.available(kind)) for title, kind in KINDS]
        listed = {name for _, found in groups for name in found}
        groups.append(("Other systems", {n: c for n, c in registered.items() if n not in listed}))
        out = []
        for title, found in groups:
            if not found:
                continue
            group = _section(self.state.document, "codes-" + nodes.make_id(title), title)
            for name, cls in sorted(found.items()):
                self.env.note_dependency(inspect.getsourcefile(cls))
                section = _section(self.state.document, f"code-{name}", f"{cls.__name__} ({name})")
                summary = (inspect.getdoc(cls) or "").split("\n")[0]
                para = nodes.paragraph()
                para += nodes.literal(text=f"{cls.__module__}.{cls.__qualname__}")
                para += nodes.Text(f": {summary}" if summary else "")
                section += para
                if cls.declared_parameters:
                    section += _table([_parameter_row(p) for p in cls.declared_parameters])
                else:
                    section += nodes.paragraph(text="No parameters.")
                group += section
            out.append(group)
        return out


class SourceFiles(SphinxDirective):
    """Each file matching the glob argument as a section with its text."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        _, pattern = self.env.relfn2path(self.arguments[0], self.env.docname)
        paths = sorted(Path(p) for p in glob.glob(pattern))
        if not paths:
            return [self.state.document.reporter.warning(f"no file matches {self.arguments[0]!r}", line=self.lineno)]
        root = Path(self.env.srcdir).parent
        out = []
        for path in paths:
            self.env.note_dependency(str(path))
            name = path.relative_to(root).as_posix()
            section = _section(self.state.document, nodes.make_id(name), name)
            text = path.read_text(encoding="utf-8")
            section += nodes.literal_block(text, text, source=str(path))
            out.append(section)
        return out


def setup(app):
    app.add_directive("code-parameters", CodeParameters)
    app.add_directive("source-files", SourceFiles)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
