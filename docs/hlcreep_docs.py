"""Sphinx directives that render hlcreep's own tables, so the reference pages
cannot drift from the code.

``hlcreep-variables``
    The table :data:`hlcreep.results.VARIABLES` (name, model units, meaning).
``hlcreep-run-contents``
    The variables, coordinates and attributes of a creep run at the default
    tolerance, as the run returns them, with units and meanings from
    :func:`hlcreep.results.describe_attribute`; ``:part: attrs_startup`` and
    ``attrs_extrapolated`` list the attributes a start-up and a creep at
    tol = 1e-5 add.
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
        from hlcreep.results import describe, describe_attribute

        runs = _runs()
        ds = runs["creep"]
        part = self.options.get("part", "data_vars")
        rows = []
        if part in ("data_vars", "coords"):
            for name, var in getattr(ds, part).items():
                units, long_name = describe(name)
                rows.append((f"``{name}``", ", ".join(var.dims) or "—", _units(units), long_name or ""))
            return _table(("variable", "dimensions", "units", "meaning"), rows)
        if part == "attrs":
            names, attrs = list(ds.attrs), ds.attrs
        else:  # the attributes other runs add: "attrs_startup", "attrs_extrapolated"
            other = runs[part.split("_", 1)[1]]
            names, attrs = [n for n in other.attrs if n not in ds.attrs], other.attrs
        for name in names:
            if name.endswith("_description"):
                continue  # folded into the meaning of what it describes
            units, meaning = describe_attribute(name, attrs)
            shown = repr(attrs[name])
            if len(shown) > 40:
                shown = textwrap.shorten(shown, 40, placeholder=" …")
            rows.append((f"``{name}``", _units(units), meaning or "", f"``{shown}``"))
        return _table(("attribute", "units", "meaning", "value in this run"), rows)


_RUNS = {}


def _runs():
    # the runs the tables describe, made once per build
    if not _RUNS:
        import hlcreep

        _RUNS["creep"] = hlcreep.creep(0.3, 0.28, dsigma=0.2)
        _RUNS["startup"] = hlcreep.startup(0.2, 0.26, 1e-2)
        _RUNS["extrapolated"] = hlcreep.creep(0.3, 0.28, dsigma=0.2, tol=1e-5)
    return _RUNS


def setup(app):
    app.add_directive("hlcreep-variables", VariablesDirective)
    app.add_directive("hlcreep-run-contents", RunContentsDirective)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
