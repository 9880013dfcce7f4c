#!/usr/bin/env python3
"""Rename the project's imports and module references to the one ``sprayboom`` namespace.

    python tools/rename_to_namespace.py                 # every tracked file
    python tools/rename_to_namespace.py FILE ...        # these files (e.g. those a merge brought in)
    python tools/rename_to_namespace.py --check [FILE ...]   # list what would change, exit 1 if any

The folders ``common/``, ``cosim/``, ... are mapped into the namespace by pyproject.toml's
``[tool.setuptools.package-dir]`` (``sprayboom.common`` is ``common/``), which this script reads.
It rewrites, idempotently:

- in Python code, ``from common.x import y`` and ``import common.x`` (tokens, not text, so a
  variable called ``plant`` is never touched);
- in Python strings and comments and in other text files (Markdown, TOML, C, Makefile), a dotted
  reference whose first two parts name a real module or sub-package (``studies.campaign``,
  ``cosim.master.simulate_system``, ``python -m models.tracks``), a ``:mod:`` role naming a
  package, and ``from pkg import`` / ``import pkg`` in code examples. Inside the braces of an
  f-string nothing is touched (there ``plant.parameters`` is an attribute).

JSON files are data records and are left as they are.
"""

from __future__ import annotations

import argparse
import io
import re
import subprocess
import sys
import tokenize
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NAMESPACE = "sprayboom"
TEXT_SUFFIXES = {".md", ".toml", ".c", ".h", ".txt", ".cfg", ".ini", ".sh", ""}


def mapped_folders() -> dict[str, str]:
    """Folder -> the name it has under the namespace (``common`` -> ``sprayboom.common``)."""
    table = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    mapping = table["tool"]["setuptools"]["package-dir"]
    return {folder: package for package, folder in mapping.items()
            if package != NAMESPACE and (ROOT / folder / "__init__.py").is_file()}


def module_names(folders: dict[str, str]) -> set[str]:
    """Every module and sub-package under its old name: ``cosim``, ``cosim.kernel``, ``cosim.master``..."""
    names = set()
    for folder in folders:
        for path in (ROOT / folder).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            names.add(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


class Renamer:
    def __init__(self) -> None:
        folders = mapped_folders()
        self.packages = set(folders)
        self.modules = module_names(folders)
        alternatives = "|".join(sorted(self.packages, key=len, reverse=True))
        # a name not preceded by a word character, a dot or a slash (then it is already
        # sprayboom.x, an attribute, or a path), followed by .name parts
        self.dotted = re.compile(rf"(?<![\w./-])({alternatives})((?:\.\w+)+)")
        self.role = re.compile(rf"(:mod:`~?)({alternatives})`")
        self.statement = re.compile(rf"(?m)^(\s*(?:>>> )?(?:from|import) )({alternatives})(?=[\s.])")

    def _dotted(self, match: re.Match) -> str:
        package, rest = match.group(1), match.group(2)
        first = rest.split(".")[1]
        if f"{package}.{first}" in self.modules:
            return f"{NAMESPACE}.{package}{rest}"
        return match.group(0)

    def text(self, text: str) -> str:
        text = self.statement.sub(lambda m: f"{m.group(1)}{NAMESPACE}.{m.group(2)}", text)
        text = self.role.sub(lambda m: f"{m.group(1)}{NAMESPACE}.{m.group(2)}`", text)
        return self.dotted.sub(self._dotted, text)

    def string_token(self, token: str) -> str:
        prefix = re.match(r"^[rRbBuUfF]*", token).group(0)
        if "f" not in prefix.lower():
            return self.text(token)
        # an f-string: only the text outside the replacement fields
        parts = re.split(r"(\{[^{}]*\})", token)
        return "".join(p if p.startswith("{") and p.endswith("}") else self.text(p) for p in parts)

    def python(self, source: str) -> str:
        tokens = list(tokenize.generate_tokens(io.StringIO(source).readline))
        edits: list[tuple[tuple[int, int], tuple[int, int], str]] = []
        for i, tok in enumerate(tokens):
            if tok.type == tokenize.STRING:
                new = self.string_token(tok.string)
            elif tok.type == tokenize.COMMENT:
                new = self.text(tok.string)
            elif tok.type == tokenize.NAME and tok.string in self.packages and self._imported(tokens, i):
                new = f"{NAMESPACE}.{tok.string}"
            else:
                continue
            if new != tok.string:
                edits.append((tok.start, tok.end, new))
        lines = source.splitlines(keepends=True)
        for (row0, col0), (row1, col1), new in reversed(edits):  # later edits first: positions stay valid
            head, tail = lines[row0 - 1][:col0], lines[row1 - 1][col1:]
            lines[row0 - 1:row1] = [head + new + tail]
        return "".join(lines)

    @staticmethod
    def _imported(tokens: list[tokenize.TokenInfo], i: int) -> bool:
        """The name right after ``from`` or ``import`` (or after a comma of an import list), not
        after a dot: the module of an import statement."""
        j = i - 1
        while j >= 0 and tokens[j].type in (tokenize.NL, tokenize.COMMENT):
            j -= 1
        if j < 0:
            return False
        previous = tokens[j]
        if previous.type == tokenize.NAME and previous.string in ("from", "import"):
            return _statement_keyword(tokens, j) == previous.string  # not "raise E from x"
        if previous.type == tokenize.OP and previous.string == ",":
            return _statement_keyword(tokens, j) == "import"
        return False

    def file(self, path: Path) -> str | None:
        """The renamed text of the file, or None for a file this script does not edit."""
        if path.suffix == ".py":
            return self.python(path.read_text(encoding="utf-8"))
        if path.suffix in TEXT_SUFFIXES and path.name != "LICENSE":
            try:
                return self.text(path.read_text(encoding="utf-8"))
            except UnicodeDecodeError:
                return None
        return None


def _statement_keyword(tokens: list[tokenize.TokenInfo], j: int) -> str | None:
    """The first keyword of the logical line holding token j (comment lines before it skipped)."""
    while j > 0 and tokens[j - 1].type not in (tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT, tokenize.ENCODING):
        j -= 1
    while tokens[j].type in (tokenize.COMMENT, tokenize.NL):
        j += 1
    return tokens[j].string if tokens[j].type == tokenize.NAME else None


# the script and the layering test hold the old names on purpose
HOLDS_OLD_NAMES = ("tools/rename_to_namespace.py", "tests/test_architecture.py")


def tracked_files() -> list[Path]:
    """Every file git tracks, but those that hold the old names on purpose."""
    listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return [ROOT / line for line in listed.splitlines() if line and line not in HOLDS_OLD_NAMES]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("files", nargs="*", type=Path, help="default: every file git tracks")
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if a file would change")
    args = parser.parse_args(argv)
    renamer = Renamer()
    skipped = {ROOT / name for name in HOLDS_OLD_NAMES}
    changed = []
    for path in [p.resolve() for p in args.files] or tracked_files():
        if path in skipped or not path.is_file():
            continue
        new = renamer.file(path)
        if new is None or new == path.read_text(encoding="utf-8"):
            continue
        changed.append(path)
        if not args.check:
            path.write_text(new, encoding="utf-8")
    for path in changed:
        print(f"{'would rename in' if args.check else 'renamed in'} {path.relative_to(ROOT)}")
    return 1 if args.check and changed else 0


if __name__ == "__main__":
    sys.exit(main())
