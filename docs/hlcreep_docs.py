"""Sphinx directives that render hlcreep's own tables, so the reference pages
cannot drift from the code.

``hlcreep-variables``
    The table :data:`hlcreep.results.VARIABLES` (name, model units, meaning).
``hlcreep-run-contents``
    The variables, coordinates and attributes of one creep run at the default
    tolerance, as the run returns them, with units and meaning looked up in the
    same table (names the table does not know are listed with their value only).
"""

from __future__ import annotations

import textwrap

from docutils.parsers.rst import directives
from sphinx.util.docutils import SphinxDirective


def _cell(text):
    # one line of reStructuredText, inline markup of the descriptions left literal
    text = " ".join(str(text).split())
    return text.replace("\\", "\\\\").replace("*", "\\*").replace("|", "\\|").replace("_", "\\_") \
        if not text.startswith("``") else text


def _table(header, rows):
    lines = [".. list-table::", "   :header-rows: 1", ""]
    for row in [header, *rows]:
        lines.append("   * - " + (_cell(row[0]) or "\\"))
        lines += ["     - " + (_cell(c) or "\\") for c in row[1:]]
    return "\n".join(lines)


def _units(units):
    return "—" if units is None else f"``{units}``"


class _Table(SphinxDirective):
    has_content = False

    def markdown(self):  # pragma: no cover - overridden
        raise NotImplementedError

    def run(self):
        return self.parse_text_to_nodes(self.markdown())


class VariablesDirective(_Table):
    def markdown(self):
        from hlcreep.results import VARIABLES

        rows = [(f"``{name}``", _units(units), long_name) for name, (units, long_name) in VARIABLES.items()]
        return _table(("name", "units", "meaning"), rows)


class RunContentsDirective(_Table):
    option_spec = {"part": directives.unchanged_required}

    def markdown(self):
        from hlcreep.results import describe

        ds = _creep_run()
        part = self.options.get("part", "data_vars")
        rows = []
        if part in ("data_vars", "coords"):
            for name, var in getattr(ds, part).items():
                units, long_name = describe(name)
                rows.append((f"``{name}``", ", ".join(var.dims) or "—", _units(units), long_name or ""))
            return _table(("variable", "dimensions", "units", "meaning"), rows)
        for name, value in ds.attrs.items():
            units, long_name = describe(name)
            shown = repr(value)
            if len(shown) > 40:
                shown = textwrap.shorten(shown, 40, placeholder=" …")
            rows.append((f"``{name}``", _units(units) if long_name else "", long_name or "",
                         f"``{shown}``" if shown else ""))
        return _table(("attribute", "units", "meaning", "value in this run"), rows)


_RUN = []


def _creep_run():
    if not _RUN:
        import hlcreep

        _RUN.append(hlcreep.creep(0.3, 0.28, dsigma=0.2))
    return _RUN[0]


def setup(app):
    app.add_directive("hlcreep-variables", VariablesDirective)
    app.add_directive("hlcreep-run-contents", RunContentsDirective)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
