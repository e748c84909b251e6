"""The documentation cannot rot: every public name has an API entry and a
docstring whose examples pass, the README is one screen and its commands are the
ones CI and the docs build run, and every shell command the docs show runs.

The Sphinx build itself (with the executed gallery) is not run here: it is the
README's documentation command, ``sphinx-build -W``, which fails on any warning
or failing example.
"""

from __future__ import annotations

import doctest
import inspect
import re
import shlex
import shutil
import sys
import tomllib
from pathlib import Path

import pytest

import hlcreep

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"

PUBLIC = [name for name in hlcreep.__all__ if name != "__version__"]

# the presets and the functions a user meets first: their docstrings must show use
MAIN = ["run", "creep", "startup", "first_activation", "relaxation", "recovery", "aged_creep",
        "oscillatory", "features", "overshoot", "yield_stress", "flow_curve",
        "stationary_state", "static_yield_stress", "write_netcdf", "Stress", "Rate", "Rest",
        "Gaussian", "Stationary"]

# Public names whose docstrings do not yet have numpydoc sections (none now): listed
# by name, as strict xfails, so that a name that gains its sections must leave the list.
WITHOUT_SECTIONS = set()


def _autosummary_names(text):
    names, inside = [], False
    for line in text.splitlines():
        if line.startswith(".. autosummary::"):
            inside = True
            continue
        if inside:
            if line.strip().startswith(":") or not line.strip():
                continue
            if not line.startswith("   "):
                inside = False
                continue
            names.append(line.strip())
    return names


def test_every_public_name_has_an_api_entry():
    entries = _autosummary_names((DOCS / "api.rst").read_text())
    assert len(entries) == len(set(entries)), "a name is listed twice in docs/api.rst"
    assert set(entries) == set(hlcreep.__all__), (
        f"missing: {sorted(set(hlcreep.__all__) - set(entries))}, "
        f"not public: {sorted(set(entries) - set(hlcreep.__all__))}")


def test_the_gallery_holds_an_example_per_preset():
    text = "\n".join(p.read_text() for p in (ROOT / "examples").glob("plot_*.py"))
    for preset in ("creep", "startup", "first_activation", "relaxation", "recovery",
                   "aged_creep", "oscillatory", "run", "fit_creep"):
        assert re.search(rf"\b(hlcreep|h)\.{preset}\(", text), preset


@pytest.mark.parametrize("name", [
    pytest.param(n, marks=pytest.mark.xfail(strict=True, reason="docstring kept elsewhere"))
    if n in WITHOUT_SECTIONS else n for n in PUBLIC])
def test_public_docstrings_have_numpydoc_sections(name):
    doc = inspect.getdoc(getattr(hlcreep, name)) or ""
    sections = set(re.findall(r"^(\w[\w ]*)\n-{3,}$", doc, flags=re.M))
    assert "Parameters" in sections, f"{name}: no Parameters section"
    if inspect.isfunction(getattr(hlcreep, name)):
        assert sections & {"Returns", "Yields"}, f"{name}: no Returns section"
    if name in MAIN:
        assert "Examples" in sections, f"{name}: no Examples section"


def _doctests(name):
    obj = getattr(hlcreep, name)
    finder = doctest.DocTestFinder(recurse=False)
    return [t for t in finder.find(obj, name, module=sys.modules[obj.__module__],
                                   globs={}) if t.examples]


@pytest.mark.parametrize("name", PUBLIC)
def test_public_docstring_examples_pass(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    tests = _doctests(name)
    if name in MAIN:
        assert tests, f"{name}: its docstring has no examples"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in tests:
        runner.run(test)
    failed, attempted = runner.summarize(verbose=False)
    assert failed == 0, f"{name}: {failed} of {attempted} examples failed (output above)"


# ------------------------------------------------------------------ the README


def _blocks(text, lang):
    return [m.group(1) for m in re.finditer(rf"^```{lang}\n(.*?)^```", text, flags=re.S | re.M)]


def _commands(text):
    out = []
    for block in _blocks(text, "bash"):
        out += [ln.split("  #")[0].strip() for ln in block.splitlines()
                if ln.strip() and not ln.lstrip().startswith("#")]
    return out


def test_readme_is_one_screen():
    assert README.stat().st_size <= 10_000, f"README.md is {README.stat().st_size} bytes"


def test_readme_commands_are_the_ones_ci_and_the_docs_run():
    ci = [ln for ln in (ROOT / ".ci" / "run").read_text().splitlines()
          if ln.startswith("python3 -m venv")]
    install = "python3 -m venv .venv && .venv/bin/pip install -q -c environment-files/requirements.txt -e"
    assert _commands(README.read_text()) == [
        f"{install} '.[workflow]' && .venv/bin/snakemake -j2",
        *ci,
        f"{install} '.[docs]' && .venv/bin/sphinx-build -W --keep-going -b html docs docs/_build/html",
    ]
    assert len(ci) == 1 and ci[0].endswith(".venv/bin/python -m pytest")


def test_readme_has_one_documentation_block():
    text = README.read_text()
    section = text.split("\n## Documentation\n", 1)[1].split("\n## ", 1)[0]
    assert len(_blocks(section, "bash")) == 1


def test_readme_links_exist():
    for target in re.findall(r"\]\(([^)#]+)\)", README.read_text()):
        if "://" not in target:
            assert (ROOT / target).exists(), target


def test_readme_python_example_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (code,) = _blocks(README.read_text(), "python")
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "run.nc").is_file()


def test_extras_named_by_the_commands_install_what_they_run():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    names = {k: {re.split(r"[<>=\[ ]", r)[0].lower() for r in v} for k, v in extras.items()}
    # snakemake --report (after the main job) imports pygments, which snakemake does not require
    assert {"snakemake", "jsonschema", "pygments"} <= names["workflow"]
    assert {"sphinx", "pydata-sphinx-theme", "numpydoc", "myst-parser",
            "sphinx-gallery"} <= names["docs"]
    pins = {ln.split("==")[0].lower() for ln in
            (ROOT / "environment-files" / "requirements.txt").read_text().splitlines()
            if "==" in ln}
    for extra in ("workflow", "docs"):
        assert names[extra] <= pins, f"{extra}: not pinned: {names[extra] - pins}"


# ------------------------------------------------------------------ shell commands in the docs

DOC_PAGES = sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.parts
                   and "auto_examples" not in p.parts)
# commands the docs may show that this module does not run, and who runs them
RUN_ELSEWHERE = set(_commands(README.read_text()))  # CI (.ci/run), the docs build, the main job
INSTALL_CORE = ("python3 -m venv .venv && .venv/bin/pip install -q -c "
                "environment-files/requirements.txt -e .")


def _doc_commands():
    cmds = []
    for page in DOC_PAGES:
        for cmd in _commands(page.read_text()):
            if cmd not in cmds:
                cmds.append(cmd)
    return cmds


def test_every_shell_command_in_the_docs_is_run_somewhere():
    for cmd in _doc_commands():
        assert cmd.startswith("hlcreep ") or cmd in RUN_ELSEWHERE or cmd == INSTALL_CORE, (
            f"a command the docs show that no test runs: {cmd!r}")


def test_core_install_command_is_the_tested_ones_without_their_extra():
    # getting_started's plain install is the install step of CI's command (and of the
    # README's others) with the extra dropped: what CI installs includes it
    for cmd in RUN_ELSEWHERE:
        step = cmd.split(" && ")[:2]
        assert re.sub(r" -e '\.\[\w+\]'$", " -e .", " && ".join(step)) == INSTALL_CORE, cmd


@pytest.mark.slow
def test_hlcreep_commands_in_the_docs_run(tmp_path, monkeypatch):
    """Each command from the repository root of a fresh checkout (its own directory:
    two pages may show commands that write the same file)."""
    from hlcreep import cli

    cmds = [c for c in _doc_commands() if c.startswith("hlcreep ")]
    assert cmds, "the docs show no hlcreep command"
    program = _blocks((DOCS / "user_guide" / "cli.md").read_text(), "yaml")[0]
    for i, cmd in enumerate(cmds):
        root = tmp_path / f"command{i}"
        shutil.copytree(ROOT / "config", root / "config")  # the sample data the commands read
        (root / "program.yaml").write_text(program)
        monkeypatch.chdir(root)
        argv = shlex.split(cmd)[1:]
        status = cli.main(argv)
        assert status in (None, 0), f"{cmd!r} exited with {status}"
        for j, arg in enumerate(argv):
            if arg in ("-o", "--plot"):
                assert (root / argv[j + 1]).stat().st_size > 0, (cmd, argv[j + 1])


# ------------------------------------------------------------------ what a run returns


def _preset_runs():
    h = hlcreep
    return {
        "creep": h.creep(0.3, 0.28, dsigma=0.2),
        "creep, extrapolated": h.creep(0.3, 0.28, dsigma=0.2, tol=1e-5),
        "creep, paper scheme": h.creep(0.3, 0.28, dsigma=0.2, scheme="paper", N=512, dt=1e-3,
                                       t_end=2.0),
        "startup": h.startup(0.2, 0.26, 1e-2),
        "first_activation": h.first_activation(0.3, 0.28, dsigma=0.2),
        "relaxation": h.relaxation(0.3, 0.26, 0.1, 2.0, 1e3),
        "recovery": h.recovery(0.3, 0.28, 0.4, 50.0, 200.0),
        "aged_creep": h.aged_creep(0.3, 0.35, gdot_pre=0.1, t_w=10.0),
        "oscillatory": h.oscillatory(0.3, h.Gaussian(0.26), gamma0=1.0, omega=1.0, cycles=2),
    }


def test_every_attribute_of_a_run_is_documented():
    """The page of what a run returns is generated from these tables: an attribute
    none of them describes would be listed without a meaning."""
    from hlcreep.results import describe_attribute

    for preset, ds in _preset_runs().items():
        missing = [n for n in ds.attrs if not n.endswith("_description")
                   and describe_attribute(n, ds.attrs)[1] is None]
        assert not missing, f"{preset}: attributes without a meaning: {missing}"


def test_the_dataset_page_is_generated_from_the_tables():
    page = (DOCS / "api" / "dataset.rst").read_text()
    for part in ("coords", "data_vars", "attrs", "attrs_startup", "attrs_extrapolated"):
        assert f":part: {part}\n" in page, part
    assert ".. hlcreep-variables::" in page


# ------------------------------------------------------------------ Python in the pages

# pages whose Python blocks run in order in one namespace (the pipeline page's
# queries need a finished main job, the model pages show no code to run)
RUNNABLE_PAGES = ["index.md", "getting_started.md", "user_guide/programs.md",
                  "user_guide/accuracy.md"]


@pytest.mark.slow
@pytest.mark.parametrize("page", RUNNABLE_PAGES)
def test_python_blocks_of_the_pages_run(page, tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    shutil.copytree(ROOT / "config", tmp_path / "config")
    monkeypatch.chdir(tmp_path)
    blocks = _blocks((DOCS / page).read_text(), "python")
    assert blocks, f"{page} shows no Python"
    namespace = {}
    for i, code in enumerate(blocks):
        exec(compile(code, f"{page}, block {i + 1}", "exec"), namespace)
