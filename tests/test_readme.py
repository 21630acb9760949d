"""The README is for users: short, every command in it one the CLI takes, no development history."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from coopslam.cli.main import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def readme_commands() -> list[str]:
    """The ``coopslam ...`` lines of the README's shell blocks, continuation lines joined, comments cut."""
    commands = []
    for block in re.findall(r"```sh\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S):
        for line in block.replace("\\\n", " ").splitlines():
            words = shlex.split(line, comments=True)
            if words and words[0] == "coopslam":
                commands.append(words)
    return commands


def test_readme_is_short():
    assert len(README.read_text(encoding="utf-8").splitlines()) <= 150


@pytest.mark.parametrize("words", readme_commands(), ids=" ".join)
def test_readme_commands_parse(words):
    build_parser().parse_args(words[1:])  # an option that no longer exists exits 2 here


def test_readme_shows_the_commands_that_matter():
    text = " ".join(" ".join(w) for w in readme_commands())
    for needed in ("coopslam demo", "coopslam map", "coopslam measure", "coopslam simulate building",
                   "coopslam simulate henhouse3d", "coopslam eval henhouse"):
        assert needed in text, needed


def test_no_development_history_in_the_readme_or_the_code():
    files = [README, *sorted((ROOT / "src").rglob("*.py"))]
    named = [str(f.relative_to(ROOT)) for f in files if re.search(r"\bsessions?\b", f.read_text(encoding="utf-8"), re.I)]
    assert not named, named


def test_the_second_house_is_the_one_the_results_name():
    """Its command carries every option bench/henhouse.py simulates the second house with."""
    import ast

    tree = ast.parse((ROOT / "bench" / "henhouse.py").read_text(encoding="utf-8"))
    second = next(ast.literal_eval(node.value) for node in tree.body if isinstance(node, ast.Assign)
                  and any(getattr(t, "id", None) == "SECOND" for t in node.targets))
    (words,) = [w for w in readme_commands() if w[:3] == ["coopslam", "simulate", "henhouse"] and "--rows" in w]
    given = dict(zip(words[5::2], words[6::2]))  # after: coopslam simulate henhouse --out DIR
    assert given == dict(zip(second[::2], second[1::2]))
