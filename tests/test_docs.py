"""The docs are tested: every fenced block of the README and of ``docs/`` runs or parses, every relative link and
image resolves, every number a page quotes from a run equals the file it comes from, and the site builds strictly.

* ``python`` blocks run, each in a fresh process in a scratch directory; a line may end in ``# docs-test: A -> B``
  to run with ``A`` replaced by ``B`` there (a short duration for a long run, say);
* ``bash`` blocks: every ``vgt7sim ...`` command parses with the CLI's own parser; one that ends in
  ``# docs-test: run`` also runs (in a scratch directory) and must exit 0; a ``python FILE.py`` names a file that
  exists; ``pip install`` lines name extras that ``pyproject.toml`` declares;
* links: ``[text](target)`` and ``![alt](target)`` with a relative target name an existing file;
* quoted numbers: ``24.7<!--data:NAME:KEY:FORMAT-->`` (the comment renders as nothing) must equal
  ``format(value, FORMAT)`` of ``KEY`` (dotted) in ``docs/data/NAME.json``, a file an experiment or the main job
  writes (``tools/update_docs_data.py`` copies them there), so a stale number fails here, not a reader.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from vgt7sim.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
from update_docs_data import QUOTED, lookup, render  # noqa: E402  (the maintainer's tool: one reading of a marker)

PAGES = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").rglob("*.md"))]
FENCE = re.compile(r"^```([\w+-]*)[^\n]*\n(.*?)^```", re.M | re.S)
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
SUBSTITUTE = re.compile(r"#\s*docs-test:\s*(.+?)\s*->\s*(.+?)\s*$")


def blocks(kind: str | None = None) -> list[tuple[Path, int, str, str]]:
    """Every fenced block: (page, line, language, text)."""
    out = []
    for page in PAGES:
        text = page.read_text()
        for m in FENCE.finditer(text):
            lang = m.group(1) or "text"
            if kind is None or lang == kind:
                out.append((page, text[:m.start()].count("\n") + 1, lang, m.group(2)))
    return out


def _id(b) -> str:
    return f"{b[0].relative_to(ROOT)}:{b[1]}"


def substituted(code: str) -> str:
    """The block with each ``# docs-test: A -> B`` line's A replaced by B (and the marker dropped)."""
    lines = []
    for line in code.splitlines():
        m = SUBSTITUTE.search(line)
        if m:
            head = line[:m.start()].rstrip()
            if m.group(1) not in head:
                raise AssertionError(f"docs-test marker: {m.group(1)!r} is not on its line {line!r}")
            line = head.replace(m.group(1), m.group(2))
        lines.append(line)
    return "\n".join(lines) + "\n"


def commands(code: str) -> list[tuple[list[str], bool]]:
    """The ``vgt7sim`` commands of a bash block: (argv after ``vgt7sim``, whether it is marked to run)."""
    out = []
    for raw in code.splitlines():
        line = raw.strip()
        for prefix in ("$ ", ".venv/bin/"):
            line = line.removeprefix(prefix)
        if not line.startswith("vgt7sim "):
            continue
        run = line.rstrip().endswith("# docs-test: run")
        out.append((shlex.split(line, comments=True)[1:], run))
    return out


def quoted_numbers(text: str) -> list[tuple[str, str, str, str]]:
    return QUOTED.findall(text)


def stale_numbers(text: str, data_dir: Path) -> list[str]:
    """Each quoted number of ``text`` that does not equal its source, as a message."""
    bad = []
    cache: dict[str, dict] = {}
    markers = len(re.findall(r"<!--data:", text))
    if markers != len(quoted_numbers(text)):  # a marker after something that is not a number (TBD, a word)
        bad.append(f"{markers - len(quoted_numbers(text))} data markers follow no number")
    for number, name, key, fmt in quoted_numbers(text):
        path = data_dir / f"{name}.json"
        if not path.exists():
            bad.append(f"{number}: no data file {path.name}")
            continue
        data = cache.setdefault(name, json.loads(path.read_text()))
        try:
            value = lookup(data, key)
        except (KeyError, IndexError, TypeError):
            bad.append(f"{number}: {name} has no {key}")
            continue
        expected = render(value, fmt)
        if expected != number:
            bad.append(f"{number} quotes {name}:{key}, which is {expected}")
    return bad


def broken_links(page: Path) -> list[str]:
    bad = []
    for target in LINK.findall(page.read_text()):
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue
        path = target.split("#", 1)[0]
        if path and not (page.parent / path).exists():
            bad.append(target)
    return bad


# ----------------------------------------------------------------------------- the checks
def _python_blocks() -> list:
    """The python blocks; those that step an environment share the worker of the environments' tests
    (``xdist_group("envstep")``), so that one process compiles the batch kernels and the rest load them."""
    return [pytest.param(b, marks=pytest.mark.xdist_group("envstep")) if "vgt7sim.gym" in b[3] else b
            for b in blocks("python")]


@pytest.mark.parametrize("block", _python_blocks(), ids=_id)
def test_every_python_block_runs(block, tmp_path) -> None:
    code = substituted(block[3])
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env,
                          timeout=300)
    assert done.returncode == 0, f"{_id(block)}\n{done.stderr[-3000:]}"


@pytest.mark.parametrize("block", blocks("bash"), ids=_id)
def test_every_command_parses_and_the_short_ones_run(block, tmp_path) -> None:
    parser = build_parser()
    extras = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"])
    for raw in block[3].splitlines():
        line = raw.strip()
        for script in re.findall(r"python3? ((?:experiments|benchmarks|mutation|tools|examples)/\S+\.py)", line):
            assert (ROOT / script).exists(), f"{_id(block)}: {script} does not exist"
        for extra in re.findall(r"pip install [^\n]*?'\.\[([\w,]+)\]'", line):
            assert set(extra.split(",")) <= extras, f"{_id(block)}: unknown extra in {line!r}"
    for argv, run in commands(block[3]):
        try:
            parser.parse_args(argv)
        except SystemExit as exc:
            raise AssertionError(f"{_id(block)}: `vgt7sim {shlex.join(argv)}` does not parse") from exc
        if run:
            done = subprocess.run([sys.executable, "-m", "vgt7sim", *argv], cwd=tmp_path, capture_output=True,
                                  text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})
            assert done.returncode == 0, f"{_id(block)}: vgt7sim {shlex.join(argv)}\n{done.stderr[-2000:]}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_link_and_image_resolves(page) -> None:
    assert not broken_links(page)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_quoted_number_equals_its_source(page) -> None:
    assert not stale_numbers(page.read_text(), ROOT / "docs" / "data")


def test_the_docs_check_what_they_say(tmp_path) -> None:
    """How much the checks above cover, and that a stale number and a broken link each fail them."""
    py, sh = blocks("python"), blocks("bash")
    cmds = [c for b in sh for c in commands(b[3])]
    links = sum(len(LINK.findall(p.read_text())) for p in PAGES)
    numbers = sum(len(quoted_numbers(p.read_text())) for p in PAGES)
    print(f"docs test: {len(PAGES)} pages, {len(py)} python blocks, {len(sh)} bash blocks with {len(cmds)} vgt7sim "
          f"commands ({sum(r for _, r in cmds)} run), {links} links and images, {numbers} quoted numbers")
    assert len(py) >= 3 and len(cmds) >= 30 and links >= 30 and numbers >= 30
    (tmp_path / "x.json").write_text(json.dumps({"a": {"b": 24.71}}))
    assert not stale_numbers("24.7<!--data:x:a.b:.1f-->", tmp_path)
    assert stale_numbers("24.8<!--data:x:a.b:.1f-->", tmp_path) == ["24.8 quotes x:a.b, which is 24.7"]
    assert stale_numbers("TBD<!--data:x:a.b:.1f-->", tmp_path) == ["1 data markers follow no number"]
    page = tmp_path / "p.md"
    page.write_text("![fig](figures/none.png) and [ok](p.md)")
    assert broken_links(page) == ["figures/none.png"]
    assert substituted("run(duration=2.0)  # docs-test: 2.0 -> 0.05") == "run(duration=0.05)\n"
    assert render(0.0071172, "x1000:.1f") == "7.1"


def test_the_changelog_names_the_version() -> None:
    import vgt7sim

    first = re.search(r"^## (\S+)", (ROOT / "CHANGELOG.md").read_text(), re.M).group(1).rstrip(":")
    assert first == vgt7sim.__version__


def test_the_readme_is_short() -> None:
    n = (ROOT / "README.md").read_text().count("\n")
    assert 120 <= n <= 210, n


def test_the_site_builds_strictly(tmp_path) -> None:
    pytest.importorskip("mkdocs")
    pytest.importorskip("material")
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
                          cwd=ROOT, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert done.returncode == 0, done.stderr[-3000:]
