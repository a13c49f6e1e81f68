"""MkDocs hook: command-line references generated from the code at build time.

- A line ``<!-- cli-help -->`` becomes the ``--help`` of ``python -m dmsh_cad``, and
  ``<!-- cli-help mesh -->`` that of its subcommand ``mesh``: a code block, ``WIDTH`` columns
  wide, from ``dmsh_cad.cli.build_parser`` itself.
- A line ``<!-- train-options mesher -->`` (or ``hole``, ``block``) becomes a table of the
  options of ``python -m agents.train mesher``: one ``--kebab-case`` flag per field of the
  run's options dataclass, its default and the comment beside the field in the source.

So the reference cannot drift from the options the programs take. An unknown name fails the build.
"""

from __future__ import annotations

import argparse
import dataclasses
import html
import inspect
import io
import re
import tokenize

#: columns of the help text (argparse would take the terminal's width)
WIDTH = 100

_CLI = re.compile(r"^<!-- cli-help(?: (?P<command>[\w-]+))? -->[ \t]*$", re.MULTILINE)
_TRAIN = re.compile(r"^<!-- train-options (?P<agent>[\w-]+) -->[ \t]*$", re.MULTILINE)


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def cli_help(command: str | None = None) -> str:
    """The ``--help`` text of ``python -m dmsh_cad [command]``."""
    from dmsh_cad.cli import build_parser

    parser = build_parser()
    if command is not None:
        commands = _subparsers(parser)
        if command not in commands:
            raise ValueError(
                f"cli-help: no subcommand {command!r} (there are {', '.join(commands)})"
            )
        parser = commands[command]
    parser.formatter_class = lambda prog: argparse.HelpFormatter(prog, width=WIDTH)
    return parser.format_help().rstrip()


def _args_class(agent: str) -> type:
    if agent == "mesher":
        from agents.train import MesherArgs

        return MesherArgs
    if agent == "hole":
        from agents.hole.train import HoleArgs

        return HoleArgs
    if agent == "block":
        from agents.block.train import BlockArgs

        return BlockArgs
    raise ValueError(f"train-options: no agent {agent!r} (there are mesher, hole, block)")


def _field_comments(cls: type) -> dict[str, str]:
    """``field -> the comment after it`` in the class bodies of ``cls`` and its bases."""
    out: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        pending = None
        for tok in tokenize.generate_tokens(io.StringIO(inspect.getsource(klass)).readline):
            if tok.type == tokenize.NAME and tok.start[1] == 4 and pending is None:
                pending = tok.string
            elif tok.type == tokenize.COMMENT and pending is not None:
                out[pending] = tok.string.lstrip("# ").strip()
            elif tok.type == tokenize.NEWLINE:
                pending = None
    return out


def train_options(agent: str) -> str:
    """A Markdown table of the options of ``python -m agents.train <agent>``."""
    cls = _args_class(agent)
    notes = _field_comments(cls)
    rows = ["| option | default | note |", "|---|---|---|"]
    for f in dataclasses.fields(cls):
        flag = "--" + f.name.replace("_", "-")
        default = "off (a flag)" if f.type in ("bool", bool) else f"`{f.default!r}`"
        note = html.escape(notes.get(f.name, ""), quote=False).replace("|", "\\|")
        rows.append(f"| `{flag}` | {default} | {note} |")
    return "\n".join(rows)


def on_page_markdown(markdown: str, page, config, files) -> str:
    markdown = _CLI.sub(lambda m: f"```text\n{cli_help(m['command'])}\n```", markdown)
    return _TRAIN.sub(lambda m: train_options(m["agent"]), markdown)
