"""The user-facing text: a short README front page, every sub-command in its table, no reference
to files outside the repository (in the docs, the shipped configs or any --help), and relative
links that resolve."""

from __future__ import annotations

import argparse
import contextlib
import io
import re
from pathlib import Path

import pytest

from companion.cli import build_parser
from sim.autopilot.node import parse_args

REPO = Path(__file__).resolve().parents[2]
README = REPO / "README.md"
DOCS = sorted((REPO / "docs").glob("*.md"))
FRONT_PAGE_MAX_BYTES = 12_000

OUTSIDE = re.compile(r"CONTRACT|DESIGN\.md|\.\./shared|/work/")
"""The developers' contract and design notes, and paths of the machines this was built on."""


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_readme_front_page_is_short() -> None:
    assert len(README.read_bytes()) <= FRONT_PAGE_MAX_BYTES


def test_readme_front_page_has_no_lab_notebook() -> None:
    text = README.read_text(encoding="utf-8")
    assert not re.search(r"\b20\d\d-\d\d-\d\d\b", text), "a date on the front page"
    assert not re.search(r"\bissue \d+", text, re.IGNORECASE), "an issue number"
    assert not re.search(r"\b[\d,]+ tests\b", text), "a test count"
    assert not re.search(r"mutation (round|score)|mutants", text, re.IGNORECASE)


def test_readme_table_lists_every_subcommand() -> None:
    rows = re.findall(r"^\| `homing (\w+)", README.read_text(encoding="utf-8"), re.MULTILINE)
    assert set(_subcommands()) <= set(rows), set(_subcommands()) - set(rows)


@pytest.mark.parametrize("path", [README, *DOCS, *sorted((REPO / "configs").rglob("*.yaml")),
                                  *sorted((REPO / "configs" / "deploy").glob("*"))],
                         ids=lambda p: str(p.relative_to(REPO)))
def test_no_file_outside_the_repository_is_cited(path: Path) -> None:
    hits = [line for line in path.read_text(encoding="utf-8").splitlines() if OUTSIDE.search(line)]
    assert hits == []


def test_no_help_text_cites_a_file_outside_the_repository() -> None:
    texts = [build_parser().format_help()]
    texts += [p.format_help() for p in _subcommands().values()]
    buf = io.StringIO()
    with pytest.raises(SystemExit), contextlib.redirect_stdout(buf):
        parse_args(["--help"])
    texts.append(buf.getvalue())
    assert "homing sim" in texts[-1]
    for text in texts:
        assert not OUTSIDE.search(text), OUTSIDE.search(text)


def _anchors(md: Path) -> set[str]:
    """GitHub's heading anchors of a Markdown file."""
    out = set()
    for line in md.read_text(encoding="utf-8").splitlines():
        m = re.match(r"#+ (.*)", line)
        if m:
            slug = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower()).replace(" ", "-")
            out.add(slug)
    return out


@pytest.mark.parametrize("path", [README, *DOCS], ids=lambda p: str(p.relative_to(REPO)))
def test_relative_links_resolve(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+://", target) or target.startswith("mailto:"):
            continue
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / file_part).resolve() if file_part else path
        assert dest.exists(), f"{path.name}: broken link {target}"
        if anchor and dest.suffix == ".md":
            assert anchor in _anchors(dest), f"{path.name}: no heading for {target}"
