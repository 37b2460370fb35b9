"""Run the code examples of a Markdown page, as tests/docs/test_doc_examples.py does for README.md
and every page under docs/ (the conventions are in docs/contributing-docs.md).

Fences are found by markdown-it-py (CommonMark), not by a regular expression, so a fence in
a list item, a longer fence that shows Markdown source, or an HTML comment are read as a
renderer reads them. Two kinds of fence run, in page order, in one working folder:

- ```python (py, python3): always, unless the line before its fence is
  ``<!-- no-run: REASON -->``; every python block of a page shares one namespace.
- ```sh (bash, shell, console): only when the line before its fence is ``<!-- run -->``;
  each line that starts with ``snowcover `` is run as ``python -m snowcover ...`` and
  must exit 0; other lines (comments, the output a page shows) are skipped.

A fence whose line before is ``<!-- output -->`` holds what the block before it (which must
run) prints: each of its non-blank lines must begin an output line, in order, where ``…``
or ``...`` stands for any text (numbers that vary from run to run).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import subprocess
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

from markdown_it import MarkdownIt

#: Info-string languages (the first word) of the blocks that run.
PYTHON_LANGS = frozenset({"python", "py", "python3"})
SHELL_LANGS = frozenset({"sh", "bash", "shell", "console"})
#: A shell line that starts with this word and a space is a documented command.
COMMAND = "snowcover"
#: Seconds one documented command may run before it counts as failed.
COMMAND_TIMEOUT_S = 120.0
#: Variables removed from a command's environment, so it runs as on a machine without one.
DISPLAY_VARIABLES = ("DISPLAY", "WAYLAND_DISPLAY")
#: In an expected-output line: any run of characters (possibly none).
WILDCARD = re.compile(r"…|\.\.\.")
#: Characters of a failed block's output quoted in its failure, at most (the last ones).
OUTPUT_TAIL_CHARS = 1500
#: A mark: an HTML comment alone before a fence; the reason follows a colon.
MARK = re.compile(r"<!--\s*(no-run|run|output)\s*(?::(.*?))?-->\s*", re.S)
#: A comment that reads like a mark (to catch a misspelt or misplaced one).
MARK_LIKE = re.compile(r"<!--\s*(no[-_ ]?run|notest|skip|run|output)\b", re.I)
#: Words of an info string that would mark a block in another tool's way.
INFO_SKIP_WORDS = frozenset({"no-run", "norun", "notest", "skip"})


class DocError(Exception):
    """A page's markup breaks the conventions; the message names the page and the line."""


@dataclass(frozen=True)
class Block:
    """One fenced block of a page: ``line`` is the 1-based line of its opening fence,
    ``lang`` the first word of its info string ("" without one), ``code`` its text, ``mark``
    the mark on the line before it ("no-run", "run", "output" or None), ``reason`` a
    no-run's reason."""

    page: Path
    line: int
    lang: str
    info: str
    code: str
    mark: str | None = None
    reason: str | None = None

    @property
    def where(self) -> str:
        return f"{self.page}:{self.line}"

    @property
    def runs(self) -> bool:
        if self.lang in PYTHON_LANGS:
            return self.mark != "no-run"
        return self.lang in SHELL_LANGS and self.mark == "run"


@dataclass(frozen=True)
class Outcome:
    """What became of one python or shell block: ``status`` is "ran", "failed", "no-run"
    (marked, ``message`` its reason) or "not marked" (a shell block without ``<!-- run -->``)."""

    block: Block
    status: str
    message: str = ""

    @property
    def failed(self) -> bool:
        return self.status == "failed"


def _lang(info: str) -> str:
    words = info.split()
    return words[0].strip("{}").lstrip(".").lower() if words else ""


def parse(text: str, page: Path) -> list[Block]:
    """Every fenced block of a page's Markdown ``text``, in page order; raises DocError for
    a mark that breaks the conventions."""
    blocks: list[Block] = []
    _collect(MarkdownIt("commonmark").parse(text), Path(page), 0, blocks)
    _check(blocks)
    return blocks


def _collect(tokens, page: Path, offset: int, out: list[Block]) -> None:
    for i, tok in enumerate(tokens):
        if tok.type == "code_block" and "```" in tok.content:
            # fences indented 4 spaces (an admonition's or a tab's body): read them too
            _collect(MarkdownIt("commonmark").parse(tok.content), page, offset + tok.map[0], out)
        elif tok.type == "html_block" and MARK_LIKE.match(tok.content.strip()):
            following = tokens[i + 1] if i + 1 < len(tokens) else None
            if following is None or following.type != "fence" or following.map[0] != tok.map[1]:
                raise DocError(f"{page}:{offset + tok.map[0] + 1}: {tok.content.strip()} must be on the "
                               "line just before a fence")
        elif tok.type == "fence":
            mark = reason = None
            before = tokens[i - 1] if i else None
            if before is not None and before.type == "html_block" and MARK_LIKE.match(before.content.strip()):
                m = MARK.fullmatch(before.content.strip() + "\n")
                if m is None:
                    raise DocError(f"{page}:{offset + before.map[0] + 1}: unknown mark {before.content.strip()}; "
                                   "the marks are <!-- no-run: REASON -->, <!-- run --> and <!-- output -->")
                mark, reason = m.group(1), (m.group(2) or "").strip() or None
            out.append(Block(page, offset + tok.map[0] + 1, _lang(tok.info), tok.info.strip(), tok.content,
                             mark, reason))


def _check(blocks: list[Block]) -> None:
    previous = None
    for b in blocks:
        skip_words = INFO_SKIP_WORDS & set(b.info.lower().split()[1:])
        if skip_words:
            raise DocError(f"{b.where}: {' '.join(sorted(skip_words))} in the info string; mark a block that "
                           "does not run with <!-- no-run: REASON --> on the line before its fence")
        if b.mark == "no-run":
            if b.lang not in PYTHON_LANGS:
                raise DocError(f"{b.where}: <!-- no-run --> on a {b.lang or 'plain'} block, which runs only "
                               "when marked <!-- run --> (sh) or never")
            if not b.reason:
                raise DocError(f"{b.where}: <!-- no-run --> needs its reason: <!-- no-run: needs a GPU -->")
        if b.mark == "run" and b.lang not in SHELL_LANGS:
            raise DocError(f"{b.where}: <!-- run --> is for sh blocks ({', '.join(sorted(SHELL_LANGS))}); "
                           "python blocks always run")
        if b.mark == "output" and (previous is None or not previous.runs):
            raise DocError(f"{b.where}: an <!-- output --> block must follow a block that runs")
        previous = b


def shell_commands(block: Block) -> list[list[str]]:
    """The documented commands of a shell block: its lines joined where one ends in a
    backslash, those that start with ``snowcover `` split as a shell would (a trailing
    ``# comment`` dropped), in order; other lines are not commands."""
    commands = []
    for line in block.code.replace("\\\n", " ").splitlines():
        text = line.strip()
        if text.startswith(COMMAND + " "):
            commands.append(shlex.split(text, comments=True))
    return commands


def command_env() -> dict[str, str]:
    """This process's environment less DISPLAY_VARIABLES."""
    return {k: v for k, v in os.environ.items() if k not in DISPLAY_VARIABLES}


def _pattern(line: str) -> re.Pattern:
    parts = WILDCARD.split(" ".join(line.split()))
    return re.compile(".*?".join(re.escape(p) for p in parts))


def missing_lines(expected: str, printed: str) -> list[str]:
    """The lines of ``expected`` (blank ones left out) that do not begin a line of
    ``printed`` in order, each after the one the previous matched; whitespace runs count
    as one space and WILDCARD stands for any text. [] when all are there."""
    lines = [" ".join(p.split()) for p in printed.splitlines()]
    missing, at = [], 0
    for want in filter(str.strip, expected.splitlines()):
        pattern = _pattern(want)
        hit = next((j for j in range(at, len(lines)) if pattern.match(lines[j])), None)
        if hit is None:
            missing.append(want.strip())
        else:
            at = hit + 1
    return missing


@contextlib.contextmanager
def _inside(folder: Path):
    before = os.getcwd()
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(before)


def _tail(text: str) -> str:
    return text[-OUTPUT_TAIL_CHARS:].rstrip()


def _run_python(block: Block, namespace: dict, folder: Path) -> tuple[str, str | None]:
    """(what the block printed, None or the error naming the page line it failed at)."""
    # as many newlines as lines above the code, so a traceback's line is the page's
    code = compile("\n" * block.line + block.code, str(block.page), "exec")
    printed = io.StringIO()
    try:
        with _inside(folder), contextlib.redirect_stdout(printed):
            exec(code, namespace)
    except (Exception, SystemExit) as e:   # any error of a documented call fails its page
        lines = [f.lineno for f in traceback.extract_tb(e.__traceback__) if f.filename == str(block.page)]
        at = f" (line {lines[-1]})" if lines else ""
        return printed.getvalue(), f"{block.where}: python block fails{at}: {type(e).__name__}: {e}"
    return printed.getvalue(), None


def _run_shell(block: Block, folder: Path, python: str) -> tuple[str, str | None]:
    """(what the commands printed, stdout and stderr together; None or the first failure)."""
    commands = shell_commands(block)
    if not commands:
        return "", f"{block.where}: marked <!-- run --> but holds no line that starts with '{COMMAND} '"
    printed = []
    for argv in commands:
        shown = shlex.join(argv)
        try:
            done = subprocess.run([python, "-m", COMMAND, *argv[1:]], cwd=folder, env=command_env(),
                                  stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                  text=True, timeout=COMMAND_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            return "".join(printed), f"{block.where}: `{shown}` ran past {COMMAND_TIMEOUT_S:g} s"
        printed.append(done.stdout)
        if done.returncode != 0:
            return "".join(printed), (f"{block.where}: `{shown}` exits {done.returncode}:\n"
                                      f"{_tail(done.stdout)}")
    return "".join(printed), None


def run_page(page: Path, folder: Path, python: str = sys.executable) -> list[Outcome]:
    """Run the python and marked shell blocks of ``page`` in page order in ``folder`` (the
    working folder of both; python blocks share one namespace), checking each output block.
    Returns one Outcome per python or shell block; raises DocError for broken markup."""
    page, folder = Path(page), Path(folder)
    blocks = parse(page.read_text(encoding="utf-8"), page)
    namespace: dict = {"__name__": "__doc_example__"}
    outcomes: list[Outcome] = []
    last: tuple[Block, str] | None = None    # the block that ran last and what it printed
    for b in blocks:
        if b.mark == "output":
            ran, printed = last
            missing = missing_lines(b.code, printed)
            if missing and outcomes[-1].status == "ran":
                outcomes[-1] = Outcome(ran, "failed", f"{ran.where}: prints other than the page says at "
                                       f"line {b.line}: no line like {missing[0]!r}; it printed:\n{_tail(printed)}")
            continue
        if b.lang not in PYTHON_LANGS | SHELL_LANGS:
            continue
        if not b.runs:
            outcomes.append(Outcome(b, "no-run" if b.mark == "no-run" else "not marked", b.reason or ""))
            continue
        if b.lang in PYTHON_LANGS:
            printed, error = _run_python(b, namespace, folder)
        else:
            printed, error = _run_shell(b, folder, python)
        if error and printed.strip() and b.lang in PYTHON_LANGS:
            error += f"\nit printed:\n{_tail(printed)}"
        outcomes.append(Outcome(b, "failed" if error else "ran", error or ""))
        last = (b, printed)
    namespace.clear()        # the renderers a page made are released with their namespace
    return outcomes
