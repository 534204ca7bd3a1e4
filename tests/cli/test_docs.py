"""The documentation as a user meets it: the README is the entry (its first lines are the two
commands that work on a fresh machine, and it stays short), every relative link and image of
README.md and docs/*.md resolves (the file, and the heading an ``#anchor`` names), the Python
API page's example runs, and ``mjslew --help`` lists every command and exit code."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
README_MAX_LINES = 220          # the "at most ~200 lines", with a margin of one screen
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
_FENCE = re.compile(r"^```.*?^```", re.S | re.M)


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    s = heading.strip().lower()
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def _anchors(md: Path) -> set:
    text = _FENCE.sub("", md.read_text(encoding="utf-8"))
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.*)$", text, re.M)}


def _links(md: Path) -> list:
    text = _FENCE.sub("", md.read_text(encoding="utf-8"))     # code blocks are not links
    return [m.group(1) for m in _LINK.finditer(text)]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_image_exists(page):
    bad = []
    for target in _links(page):
        if re.match(r"^[a-z]+:", target):                     # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            bad.append(f"{target}: no file {dest}")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            bad.append(f"{target}: no heading #{anchor} in {dest.name}")
    assert not bad, f"{page.name}: " + "; ".join(bad)


def test_readme_is_short_and_starts_with_the_two_commands():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_MAX_LINES
    assert lines[0].startswith("# mjslew")
    block = lines[lines.index("```bash") + 1:]
    main_cmd, test_cmd = block[0], block[1]
    assert lines.index("```bash") <= 3 and block[2] == "```"  # the two commands come first
    assert "pip install -e ." in main_cmd and "mjslew run " in main_cmd
    # the test command is the one CI runs on a fresh machine: .ci/run's install and pytest lines
    ci = [ln.strip() for ln in (ROOT / ".ci/run").read_text().splitlines()
          if ln.strip() and not ln.lstrip().startswith("#")]
    ci_pytest = next(ln for ln in ci if "pytest" in ln)
    ci_pip = next(ln for ln in ci if "pip install" in ln)
    assert ci_pytest in test_cmd, (ci_pytest, test_cmd)
    assert shlex.split(ci_pip)[-1] in shlex.split(test_cmd.split("&&")[2]), (ci_pip, test_cmd)
    assert "libosmesa6" in test_cmd and "libosmesa6" in (ROOT / ".ci/run").read_text()


def test_readme_indexes_every_docs_page():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    linked = {Path(t.partition("#")[0]).name for t in _links(ROOT / "README.md")}
    missing = [p.name for p in (ROOT / "docs").glob("*.md") if p.name not in linked]
    assert not missing, f"docs pages the README does not link: {missing}"
    assert "docs/claims.md" in readme


def test_python_api_example_runs(tmp_path):
    """The first python block of docs/python-api.md, run as a user would (a fresh process in
    an empty folder): it flies a short open-loop slew and asserts the summary's tip at t_f is
    the trajectory's (in m and ft) and that a saved trajectory loads back equal."""
    text = (ROOT / "docs" / "python-api.md").read_text(encoding="utf-8")
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    script = tmp_path / "example.py"
    script.write_text(code)
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert re.search(r"t_f = 5\.013 s; tip at t_f: MuJoCo -1\.5\d\d ft", r.stdout), r.stdout
    # the peak hub torque of an open-loop bang-bang slew is its feedforward I_C c, nothing else
    m = re.search(r"peak hub torque T3 ([\d.]+) N m \(feedforward I_C c = ([\d.]+) N m\)", r.stdout)
    assert m and m.group(1) == m.group(2), r.stdout


def test_help_lists_every_command_and_exit_code():
    from mjslew.cli import _COMMANDS, build_parser
    from mjslew.errors import EXIT
    text = build_parser().format_help()
    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    for name in sub.choices:
        assert re.search(rf"^\s+{re.escape(name)}\b", text, re.M), f"`{name}` missing from mjslew --help"
    for code in EXIT.values():
        assert re.search(rf"^\s+{code}\s", text, re.M), f"exit code {code} missing from mjslew --help"
    assert "docs/" in text and len(_COMMANDS) > 0
    assert "pin_blas" not in text                          # the module docstring is not the help


def _examples(text: str) -> list:
    """The ``mjslew ...`` command lines of a help text (after ``e.g.`` or indented), without
    comments, shell redirections and ``;``-joined seconds split apart."""
    out = []
    for ln in text.splitlines():
        s = ln.strip()
        s = s[5:] if s.startswith("e.g. ") else s
        if not s.startswith("mjslew "):
            continue
        for cmd in s.split(";"):
            cmd = cmd.split("#")[0].split(">")[0].strip()
            if cmd:
                out.append(shlex.split(cmd)[1:])
    return out


def test_every_example_in_the_help_texts_parses():
    """An example that names a removed option or a wrong command would teach the user an
    error: each one is parsed by the real parser (not run)."""
    from mjslew.cli import build_parser
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    texts = [parser.format_help()] + [q.format_help() for q in sub.choices.values()]
    examples = [e for t in texts for e in _examples(t)]
    assert len(examples) >= 15
    for argv in examples:
        try:
            parser.parse_args(argv)
        except SystemExit:
            pytest.fail(f"help example does not parse: mjslew {' '.join(argv)}")
    assert sub.choices["run"].prog == "mjslew run"


def test_cli_page_lists_the_exit_codes_of_the_code():
    from mjslew.errors import EXIT
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    table = dict(re.findall(r"^\| (\d+) \| `(\w+)` \|", text, re.M))
    assert {int(c): k for c, k in table.items()} == {c: k for k, c in EXIT.items()}
