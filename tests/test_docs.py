"""The documentation site: its generated references agree with the code, and the built site
renders in headless Chromium.

The scenario key reference is compared with what the reader accepts (each listed key passes
the unknown-key check, a made-up one does not), the CLI reference with the parsers, the error
list with ``ftsmc_pin.errors``, the API page with ``ftsmc_pin.__all__`` and the generated
import table with the modules a fresh interpreter really loads. The site test builds the site
(``mkdocs build --strict``) unless ``FTSMC_PIN_SITE_DIR`` names one built already (``.ci/run``
does), then loads pages in Chromium.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_gen"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import reference  # noqa: E402
from browser import chromium_path, dump_dom  # noqa: E402

from ftsmc_pin.errors import ScenarioError  # noqa: E402

_VALID = {
    "duration": 1.0,
    "system": {"kind": "pendulum"},
    "reference": {"type": "paper_example1"},
    "controllers": [{"type": "li_cai"}],
}


def _unknown_key_error(data: dict) -> str | None:
    """The unknown-key message parse_scenario gives for ``data``, or None (any other error,
    e.g. a bad value for a key given a placeholder, is not about the key's name)."""
    from ftsmc_pin.scenario.file import parse_scenario

    try:
        parse_scenario(data)
    except ScenarioError as exc:
        return str(exc) if "unknown key" in str(exc) else None
    return None


_PLACEHOLDER = object()


@pytest.mark.parametrize("table", ["top level", "system", "initial", "simulation", "metrics"])
def test_every_listed_key_is_accepted_and_no_other(table):
    """Each key the reference lists for a fixed table passes the reader's unknown-key check;
    a misspelt one is refused, naming the closest valid key."""
    listed = reference.scenario_tables()[table]
    for key in listed:
        data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in _VALID.items()}
        if table == "top level":
            data.setdefault(key, _PLACEHOLDER)
        else:
            data.setdefault(table, {})[key] = _PLACEHOLDER
        assert _unknown_key_error(data) is None, (table, key)
    key = sorted(listed)[0]
    data = {**_VALID}
    if table == "top level":
        data[key + "x"] = 1
    else:
        data[table] = {key + "x": 1}
    message = _unknown_key_error(data)
    assert message is not None and f"did you mean '{key}'" in message, message


def test_reference_and_disturbance_keys_are_the_builders():
    """Each reference / disturbance type accepts the keys the reference lists for it, and a
    misspelt key or a ``typ`` instead of ``type`` is named with the closest valid key."""
    from ftsmc_pin.reference.parse import reference_from_dict, signal_from_dict

    tables = reference.scenario_tables()
    for prefix, build in (("reference", reference_from_dict), ("disturbance", signal_from_dict)):
        kinds = [t.split(".", 1)[1] for t in tables if t.startswith(prefix + ".")]
        assert kinds
        for kind in kinds:
            for key in tables[f"{prefix}.{kind}"] - {"type"}:
                try:
                    build({"type": kind, key: _PLACEHOLDER})
                except ScenarioError as exc:
                    assert "unknown key" not in str(exc), (prefix, kind, key, exc)
                except Exception:  # noqa: BLE001 (a placeholder value: not about the key)
                    pass
            with pytest.raises(ScenarioError, match="unknown key"):
                build({"type": kind, "no_such_key": 1})
    with pytest.raises(ScenarioError, match=r"'typ' \(did you mean 'type'\?\)"):
        reference_from_dict({"typ": "paper_eq51"})


def test_scenario_reference_lists_every_key_of_the_validator():
    """The generated page names every key of every table, and the fixed tables are exactly
    the reader's own sets."""
    from ftsmc_pin.scenario import file

    tables = reference.scenario_tables()
    assert tables["top level"] == file._TOP_KEYS
    assert tables["system"] == file._SYSTEM_KEYS
    assert tables["simulation"] == file._SIM_KEYS
    text = reference.scenario_keys()
    for table, keys in tables.items():
        for key in keys:
            assert f"`{key}`" in text, (table, key)
    # every row says what the key means (its dataclass documents every field)
    empty = [r for r in text.splitlines() if r.startswith("| `") and r.rstrip().endswith("|  |")]
    assert empty == [], empty


def test_cli_reference_lists_every_option():
    """Every option and positional of every command is on the CLI page."""
    text = reference.cli()
    commands = reference.cli_commands()
    assert set(commands) >= {"run", "bounds", "view", "sweep"}
    for command, names in commands.items():
        section = text.split(f"### ftsmc-pin {command}\n", 1)[1].split("\n### ", 1)[0]
        for name in names:
            assert name in section, (command, name)


def test_error_list_and_api_page_cover_the_package():
    """Every exception class of ftsmc_pin.errors is in the hierarchy, every public name has
    its directive on the API page."""
    import inspect

    import ftsmc_pin
    from ftsmc_pin import errors

    text = reference.errors()
    for name, cls in inspect.getmembers(errors, inspect.isclass):
        if cls.__module__ == errors.__name__:
            assert f"**`{name}`**" in text, name
    api = reference.api()
    for name in ftsmc_pin.__all__:
        assert re.search(rf"^::: ftsmc_pin\.[\w.]+\.{name}$", api, re.MULTILINE), name


@pytest.mark.parametrize("module", ["result", "controllers/base", "simulate/kernel", "metrics"])
def test_import_table_matches_what_python_loads(module):
    """The modules the table says a module imports at load are loaded by importing it in a
    fresh interpreter (an independent reading of the same imports)."""
    at_load, _ = reference.package_imports()[module]
    code = (
        "import sys, ftsmc_pin." + module.replace("/", ".") + "\n"
        "print(' '.join(m for m in sys.modules if m.startswith('ftsmc_pin.')))"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    ).stdout.split()
    loaded = {m.split(".", 1)[1].replace(".", "/") for m in out}
    assert at_load <= loaded, at_load - loaded


# --------------------------------------------------------------------------------------------
# the built site in Chromium

#: Why a browser test is skipped. The site's tests in Chromium build the site (about 15 s)
#: and start a browser per page: they are marked slow.
NO_CHROMIUM = "no /usr/bin/chromium (apt-get install -y chromium)"

#: appended to a copy of a page: after load, the page's <body> lists the images that did not
#: load (complete with a natural width of 0), so --dump-dom shows them.
_IMAGE_CHECK = (
    "<script>window.addEventListener('load', () => {"
    "const bad = [...document.images].filter(i => !(i.complete && i.naturalWidth > 0));"
    "document.body.setAttribute('data-images', document.images.length);"
    "document.body.setAttribute('data-broken', bad.map(i => i.getAttribute('src')).join(' '));"
    "});</script>"
)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    given = os.environ.get("FTSMC_PIN_SITE_DIR")
    if given:
        return Path(given)
    out = tmp_path_factory.mktemp("site")
    env = {
        **os.environ,
        "PYTHONPATH": str(ROOT),
        "NO_MKDOCS_2_WARNING": "1",
        "FTSMC_PIN_DOCS_NOTEBOOK": "skip",  # the notebook page is not checked here: 25 s less
    }
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


#: appended to a copy of a page: after load, the page's <body> lists the code blocks whose
#: lines are wider than the block (their ends hidden until one scrolls: the site wraps them),
#: the tables wider than their column that sit in no box that scrolls, and how many of each
#: it measured.
_LAYOUT_CHECK = (
    "<script>window.addEventListener('load', () => {"
    "const column = document.querySelector('.md-content').getBoundingClientRect();"
    "const codes = [...document.querySelectorAll('.md-content pre > code')];"
    "const tables = [...document.querySelectorAll('.md-content table')];"
    "const scrolls = el => {"
    "  for (let e = el.parentElement; e && e !== document.body; e = e.parentElement) {"
    "    const o = getComputedStyle(e).overflowX;"
    "    if (o === 'auto' || o === 'scroll') return true;"
    "  }"
    "  return false;"
    "};"
    "const bad = ["
    "  ...codes.filter(c => c.scrollWidth > c.clientWidth + 1),"
    "  ...tables.filter(t => t.getBoundingClientRect().right > column.right + 1 && !scrolls(t)),"
    "];"
    "document.body.setAttribute('data-boxes', codes.length + tables.length);"
    "document.body.setAttribute('data-clipped',"
    "  bad.map(e => e.tagName + ':' + e.textContent.trim().slice(0, 40)).join(' | '));"
    "});</script>"
)

#: A reST role as Sphinx writes it (a colon, the role's name, a colon, then the target in
#: backticks; in a page's HTML the backticks have
#: become a <code> element): mkdocstrings does not read these, so one in a page means a
#: docstring that the site shows raw.
_RAW_ROLE = re.compile(r":(?:func|class|meth|attr|data|mod|exc|obj|const):(?=[\s`<])")


def _render(
    site: Path, page: str, tmp: Path, check: str = _IMAGE_CHECK, size: tuple[int, int] = (400, 300)
) -> str:
    """The DOM of ``page`` after load, from a copy of the site with ``check`` added."""
    copy = tmp / "site"
    if not copy.exists():
        shutil.copytree(site, copy)
    html = (copy / page).read_text(encoding="utf-8")
    checked = copy / f"_checked_{page}"
    checked.write_text(html.replace("</body>", check + "</body>"), encoding="utf-8")
    return dump_dom(checked.as_uri(), budget_ms=5000, size=size)


def _text(dom: str) -> str:
    body = re.sub(r"<(script|style)\b.*?</\1>", " ", dom, flags=re.DOTALL)
    return re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", body))


@pytest.mark.slow
@pytest.mark.skipif(chromium_path() is None, reason=NO_CHROMIUM)
@pytest.mark.parametrize(
    "page, must_read",
    [
        ("index.html", ("Ξ̇1 = Ξ2", "χ^φ(s)", "Where to go")),
        ("paper.html", ("Ξ1 → 0", "χ^φ", "The equations and the functions")),
        ("api.html", ("FTSMC ( nv , dt", "Bases: CompiledController")),
    ],
)
def test_site_pages_render_with_symbols_and_images(site, tmp_path, page, must_read):
    """The index, a guide page and the API page (with FTSMC) render in Chromium: the
    equations' symbols are in the page text and every image loaded."""
    dom = _render(site, page, tmp_path)
    text = _text(dom)
    for phrase in must_read:
        assert phrase in text, (page, phrase)
    images = re.search(r'data-images="(\d+)"', dom)
    broken = re.search(r'data-broken="([^"]*)"', dom)
    assert images is not None and broken is not None, "the image check did not run"
    assert broken.group(1) == "", (page, broken.group(1))
    if page == "api.html":  # the symbols of FTSMC's own docstring
        section = text.split("FTSMC ( nv , dt", 1)[1].split("Bases:", 2)[1]
        assert "Ξ1 = y − y_des" in section and "χ^φ(s)" in section, section[:400]
    if page == "index.html":
        assert int(images.group(1)) >= 1  # the figure of the home page


@pytest.mark.slow
@pytest.mark.skipif(chromium_path() is None, reason=NO_CHROMIUM)
@pytest.mark.parametrize("page", ["api.html", "scenario-reference.html", "cli.html"])
def test_reference_pages_show_no_raw_sphinx_role(site, tmp_path, page):
    """The generated reference pages, as Chromium renders them, contain no reST role: every
    cross-reference of a docstring became a link or plain code."""
    text = _text(_render(site, page, tmp_path))
    assert len(text) > 2000, text[:200]  # the page rendered its generated content
    found = sorted({m.group(0) for m in _RAW_ROLE.finditer(text)})
    assert not found, (page, found, text[text.find(found[0]) - 80 :][:200] if found else "")


@pytest.mark.slow
def test_no_page_of_the_built_site_has_a_raw_role(site):
    """Every page of the built site (its HTML, the search index included) is free of reST
    roles, the pages Chromium is not started for too."""
    offenders = {}
    for path in sorted(site.rglob("*.html")) + sorted(site.rglob("search_index.json")):
        hits = _RAW_ROLE.findall(path.read_text(encoding="utf-8", errors="replace"))
        if hits:
            offenders[str(path.relative_to(site))] = len(hits)
    assert not offenders, offenders


@pytest.mark.slow
@pytest.mark.skipif(chromium_path() is None, reason=NO_CHROMIUM)
@pytest.mark.parametrize(
    "page", ["index.html", "getting-started.html", "api.html", "scenario-reference.html"]
)
def test_code_blocks_and_tables_fit_or_scroll_at_1280_px(site, tmp_path, page):
    """At a 1280 px wide window no code block or table is cut off: every line of a code block
    fits its block, and a table fits its column or sits in a box that scrolls sideways."""
    dom = _render(site, page, tmp_path, check=_LAYOUT_CHECK, size=(1280, 900))
    boxes = re.search(r'data-boxes="(\d+)"', dom)
    clipped = re.search(r'data-clipped="([^"]*)"', dom)
    assert boxes is not None and clipped is not None, "the layout check did not run"
    assert int(boxes.group(1)) >= 1, page
    assert clipped.group(1) == "", (page, clipped.group(1))
