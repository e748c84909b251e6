"""Code versions of the pipeline stages: reruns when the code changes, and only then.

Snakemake does not see edits to the package a job imports, so every rule carries
in its ``params`` the version of the code that computes its output.  A version
is a hash over the *syntax trees* of the modules the stage executes (the static
import closure of its entry modules within ``hlcreep``), with docstrings
removed: comments, docstrings, blank lines and formatting do not change it;
any change to a statement, a constant or an expression does (conservatively,
also a rename).  The run stage adds the versions of the libraries that shape
the numbers (numpy, scipy, numba, llvmlite).

Modules that only attach metadata or write files (``hlcreep.results``,
``hlcreep._version``) and the workflow package itself are left out of the run
stage's closure: they change files, not numbers, and a file whose format
changed is caught by the store's validation instead.

``python -m hlcreep.workflow.versions`` prints the stage versions;
``--history REV..REV`` counts, over commits, how often the text of the run
stage's modules changed and how often its version did.
"""

from __future__ import annotations

import ast
import hashlib
import os
from functools import lru_cache
from importlib import metadata
from pathlib import Path

PACKAGE = "hlcreep"
ROOT = Path(__file__).resolve().parents[2]

#: never part of the run stage's version: metadata, the package version, the workflow
RUN_EXCLUDE = ("hlcreep.results", "hlcreep._version", "hlcreep.workflow", "hlcreep")
NUMERIC_LIBRARIES = ("numpy", "scipy", "numba", "llvmlite")


_BODIES = (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)


def _is_docstring(stmt):
    return (isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant)
            and isinstance(stmt.value.value, str))


@lru_cache(maxsize=None)
def _parsed(src):
    """(imports, normalised source) of a source text, in one parse and one walk.

    ``imports`` are ``(level, module, names)`` of every import statement anywhere in
    the file (function-level imports included); the normalised source is the syntax
    tree without docstrings, without line numbers.
    """
    tree = ast.parse(src)
    imports = []
    for node in ast.walk(tree):
        if isinstance(node, _BODIES):
            if node.body and _is_docstring(node.body[0]):
                node.body = node.body[1:] or [ast.Pass()]
        elif isinstance(node, ast.Import):
            imports.extend((0, a.name, ()) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            imports.append((node.level, node.module, tuple(a.name for a in node.names)))
    return tuple(imports), ast.dump(tree, annotate_fields=True, include_attributes=False)


def normalised_source(source):
    """The syntax tree of ``source`` without docstrings, as a stable string."""
    return _parsed(source)[1]


def _file(path):
    src = Path(path).read_text(encoding="utf8")
    return (*_parsed(src), src)


def _module_file(name, root=ROOT):
    rel = Path(*name.split("."))
    for cand in (root / rel.with_suffix(".py"), root / rel / "__init__.py"):
        if cand.is_file():
            return cand
    return None


def _excluded(name, exclude):
    return any(name == e or (e != PACKAGE and name.startswith(e + ".")) for e in exclude)


def closure(entries, exclude=(), root=ROOT):
    """Files of the hlcreep modules reachable from ``entries`` by static imports."""
    seen, files, todo = set(), {}, list(entries)
    while todo:
        name = todo.pop()
        if name in seen or _excluded(name, exclude):
            continue
        seen.add(name)
        path = _module_file(name, root)
        if path is None:
            continue  # an attribute imported from a module, not a module
        files[name] = path
        # relative imports resolve against the package: for a package's __init__
        # the package itself, for a module its parent
        pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        for dep in _imports_in(pkg, _file(path)[0]):
            todo.append(dep)
    return dict(sorted(files.items()))


def _imports_in(pkg, imports):
    out = set()
    for level, module, names in imports:
        if level:
            base = pkg.split(".")[: len(pkg.split(".")) - level + 1]
            mod = ".".join(base + ([module] if module else []))
        else:
            mod = module or ""
        if mod.split(".")[0] != PACKAGE:
            continue
        out.add(mod)
        out.update(f"{mod}.{n}" for n in names)
    return out


def _hash_files(files, root=ROOT, text=False):
    h = hashlib.sha256()
    for name, path in files.items():
        _, norm, src = _file(path)
        h.update(name.encode())
        h.update(b"\0")
        h.update((src if text else norm).encode())
        h.update(b"\0")
    return h.hexdigest()[:16]


def library_versions(names=NUMERIC_LIBRARIES):
    out = {}
    for n in names:
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            out[n] = "absent"
    return out


@lru_cache(maxsize=None)
def run_version(modules):
    """Version of the run stage of a protocol whose solve function calls ``modules``."""
    override = os.environ.get("HLCREEP_SOLVER_VERSION")
    if override:  # to force (or to test) a rerun of every run
        return override
    files = closure(modules, RUN_EXCLUDE)
    if not files:
        raise ValueError(f"run stage modules {modules} name no module of hlcreep that computes "
                         "(name the modules the solve function calls, not the package)")
    code = _hash_files(files)
    libs = ",".join(f"{k}={v}" for k, v in library_versions().items())
    return f"{code}-{hashlib.sha256(libs.encode()).hexdigest()[:8]}"


@lru_cache(maxsize=None)
def stage_version(modules):
    """Version of a later stage (cubes, analyses, figures): its code, metadata included."""
    return _hash_files(closure(modules, ("hlcreep._version",)))


def versions():
    """Every stage's version: ``run:<protocol>``, ``cube``, ``analysis``, ``figure``."""
    from .protocols import PROTOCOLS

    out = {f"run:{p.name}": run_version(p.modules) for p in PROTOCOLS.values()}
    out["cube"] = stage_version(("hlcreep.cubes", "hlcreep.workflow.batches"))
    out["analysis"] = stage_version(("hlcreep.workflow.analyses", "hlcreep.analysis"))
    out["figure"] = stage_version(("hlcreep.workflow.figures", "hlcreep.plotting"))
    return out


def history(rev_range, modules=("hlcreep.protocols", "hlcreep.stationary"), root=ROOT):
    """Over the commits of ``rev_range`` that touch the run stage's files: how often
    the text hash changed and how often the syntax-tree version did.

    The closure is taken at each commit.  Returns a list of
    ``(commit, text_changed, version_changed)`` and prints nothing.
    """
    import shutil
    import subprocess
    import tempfile

    revs = subprocess.run(["git", "-C", str(root), "rev-list", "--reverse", rev_range],
                          capture_output=True, text=True, check=True).stdout.split()
    rows, last = [], None
    with tempfile.TemporaryDirectory() as tmp:
        for rev in revs:
            archive = subprocess.run(["git", "-C", str(root), "archive", rev, "hlcreep"],
                                     capture_output=True, check=True).stdout
            subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
            files = closure(modules, RUN_EXCLUDE, root=Path(tmp))
            cur = (_hash_files(files, text=True), _hash_files(files))
            if last is not None and cur[0] != last[0]:
                rows.append((rev[:8], True, cur[1] != last[1]))
            last = cur
            shutil.rmtree(Path(tmp) / "hlcreep")
    return rows


if __name__ == "__main__":  # pragma: no cover
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--history", metavar="REV..REV", help="count text vs version changes")
    args = ap.parse_args()
    if args.history:
        rows = history(args.history)
        n_code = sum(1 for r in rows if r[2])
        for rev, _, changed in rows:
            print(f"{rev}  version {'changed' if changed else 'unchanged (docs/comments only)'}")
        print(f"{len(rows)} commits changed the run stage's text; {n_code} changed its version; "
              f"{len(rows) - n_code} would have rerun every run for no change in the code")
    else:
        for k, v in versions().items():
            print(f"{k:24s} {v}")
