"""Pages written from the code itself when the site is built: every solver option from its
one declaration, and the commands' --help, so that the reference cannot fall out of step."""

from __future__ import annotations

import contextlib
import io
import re

MARKER = re.compile(r"<!-- generated: ([a-z-]+) -->")


def _options():
    from aej.methods import SolverSettings, option_sections
    from aej.options import allowed, options_of

    def table(key, cls):
        rows = [f"### `{key}`", "", "| option | kind | default | allowed | meaning |",
                "|---|---|---|---|---|"]
        for name, spec, default in options_of(cls):
            bounds = allowed(spec, quote=lambda c: f"`{c}`", join=", ")
            shown = "unset" if default is None else f"`{default!r}`".replace("'", "")
            doc = spec.doc.replace("|", "\\|")
            rows.append(f"| `{name}` | {spec.kind} | {shown} | {'; '.join(bounds) or '-'} "
                        f"| {doc} |")
        return "\n".join(rows) + "\n"

    parts = [table("solver", SolverSettings)]
    parts += [table(f"solver.{key}", cls) for key, cls in option_sections().items()]
    return "\n".join(parts)


def _help(main, argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        try:
            main(argv)
        except SystemExit:
            pass
    return "```text\n" + out.getvalue().rstrip() + "\n```\n"


def _cli():
    from aej.cli import main as run
    from codegen.cli import main as gen

    return "\n".join([
        "### `aej-run`", "", _help(run, ["--help"]),
        "### `aej-run paper`", "", _help(run, ["paper", "--help"]),
        "### `aej-run ci-map`", "", _help(run, ["ci-map", "--help"]),
        "### `aej-gen`", "", _help(gen, ["--help"])])


GENERATORS = {"options": _options, "cli": _cli}


def on_page_markdown(markdown, page, config, files):
    return MARKER.sub(lambda m: GENERATORS[m.group(1)](), markdown)
