"""The repository stands alone: a fresh clone has no sibling folders and none of the paths of the machine it was
written on, so no tracked file may send its reader there (docs/paper.md holds what we use from the paper).

The forbidden strings are assembled from parts, so that this file does not match itself.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

_SHARED = "shared"
_WORK = "wo" + "rk"
# What a clone lacks: the sibling folder beside the repository, its paper and notes, and the build machine's
# absolute work tree, which counts only as the start of a path, not inside a URL or a longer path.
FORBIDDEN = [
    (re.compile(re.escape(".." + "/" + _SHARED)), "a folder outside the repository"),
    (re.compile(re.escape(_SHARED + "/" + "paper")), "the paper's folder outside the repository"),
    (re.compile(re.escape(_SHARED + "/" + "notes")), "the notes folder outside the repository"),
    (re.compile(r"(?<![\w.~:/-])/" + "work" + "/"), "an absolute path of the build machine"),
]
# Markdown links and images: [text](target) or ![alt](target), target without a title.
MD_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")


def _tracked_text_files(repo: Path) -> list[Path]:
    if shutil.which("git") is None or not (repo / ".git").exists():
        pytest.skip("not a git checkout: the tracked files are unknown")
    listing = subprocess.run(["git", "-C", str(repo), "ls-files", "-z"], check=True, capture_output=True).stdout
    files = []
    for name in listing.decode("utf-8").split("\0"):
        path = repo / name
        if not name or not path.is_file():  # deleted in the work tree but not yet in the index
            continue
        data = path.read_bytes()
        if b"\0" in data:  # binary (plots): no text to point anywhere
            continue
        files.append(path)
    return files


def find_outside_references(repo: Path, files: list[Path]) -> list[str]:
    """One 'file:line: points to what: text' entry per line with a forbidden string."""
    hits = []
    for path in files:
        text = path.read_text(encoding="utf-8", errors="replace")
        for lineno, line in enumerate(text.splitlines(), 1):
            whats = [what for pattern, what in FORBIDDEN if pattern.search(line)]
            if whats:
                hits.append(f"{path.relative_to(repo)}:{lineno}: points to {' and '.join(whats)}: {line.strip()}")
    return hits


def find_broken_links(repo: Path, files: list[Path]) -> list[str]:
    """Relative Markdown links whose target is not a file or folder inside the repository."""
    hits = []
    root = repo.resolve()
    for path in files:
        if path.suffix != ".md":
            continue
        for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for target in MD_LINK.findall(line):
                if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I) or target.startswith("#"):
                    continue  # URL, mailto, or an anchor in the same page
                rel = target.split("#", 1)[0]
                dest = (path.parent / rel).resolve()
                if not dest.is_relative_to(root):
                    hits.append(f"{path.relative_to(repo)}:{lineno}: link leaves the repository: {target}")
                elif not dest.exists():
                    hits.append(f"{path.relative_to(repo)}:{lineno}: link to a missing file: {target}")
    return hits


def test_no_tracked_file_points_outside_the_repository(repo_dir: Path) -> None:
    hits = find_outside_references(repo_dir, _tracked_text_files(repo_dir))
    assert not hits, (
        "these lines point outside the repository, which a clone does not have; cite docs/paper.md (the paper "
        "and our corrections) or another file in the repository instead:\n  " + "\n  ".join(hits)
    )


def test_markdown_links_stay_inside_the_repository(repo_dir: Path) -> None:
    hits = find_broken_links(repo_dir, _tracked_text_files(repo_dir))
    assert not hits, "broken or outside Markdown links:\n  " + "\n  ".join(hits)


def test_checks_catch_what_they_are_for(tmp_path: Path) -> None:
    # The checks themselves, on files made for them: every forbidden form is caught with file and line, and
    # the look-alikes that are fine (a URL, a longer path, the word 'shared') are not.
    bad = tmp_path / "bad.md"
    bad.write_text(
        "ok line\n"
        "see ../" + _SHARED + "/paper/NOTES.md\n"
        "facts in " + _SHARED + "/notes/design-facts.md\n"
        "at /" + _WORK + "/main/README.md\n"
        "[notes](../" + _SHARED + "/x.md) and [gone](missing.md) and [here](bad.md#top)\n",
        encoding="utf-8",
    )
    good = tmp_path / "good.c"
    good.write_text(
        # A URL and a relative path that merely contain the folder's name are no reference outside the repo
        # (the name is spliced so that this file itself holds no such text).
        "/* used by both processes; https://example.org/" + _WORK + "/page; build/" + _WORK + "/x; docs/paper.md */\n",
        encoding="utf-8",
    )
    hits = find_outside_references(tmp_path, [bad, good])
    assert [h.split(": points")[0] for h in hits] == ["bad.md:2", "bad.md:3", "bad.md:4", "bad.md:5"]
    assert "a folder outside the repository and the paper's folder" in hits[0]
    links = find_broken_links(tmp_path, [bad, good])
    assert links == [
        "bad.md:5: link leaves the repository: ../" + _SHARED + "/x.md",
        "bad.md:5: link to a missing file: missing.md",
    ]
