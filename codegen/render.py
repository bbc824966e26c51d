"""Rendering a derived model into ``generated/<robot>.py`` through jinja2.

The template is fed plain data (strings and lists) and rendered with a strict
environment, so a missing value is an error, not an empty string. Only names
that passed the identifier check reach the template; the source path reaches it
only as a JSON literal, and the header (``aej.provenance``) only as plain text.
"""

from __future__ import annotations

import os
import pprint
from pathlib import Path

import jinja2

from aej.provenance import with_header

from .derive import Derived
from .printer import print_block

TEMPLATE = "model.py.jinja"
TEMPLATE_DIR = Path(__file__).parent / "templates"


def environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATE_DIR),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )


def _function(robot, name, inputs, outputs, names, definitions=()):
    """Plain data for one CasADi function: inputs, temporaries and output entries."""
    temporaries, entries = print_block([M for _, M in outputs], names, definitions)
    return {
        "name": f"{robot}_{name}",
        "key": name,
        "inputs": [{"name": n, "size": len(syms),
                    "unpack": [(names[s], i) for i, s in enumerate(syms)]} for n, syms in inputs],
        "temporaries": temporaries,
        "outputs": [{"name": out_name, "rows": M.rows, "cols": M.cols, "entries": e}
                    for (out_name, M), e in zip(outputs, entries)],
    }


def render(derived: Derived, source: str) -> str:
    """The source text of the generated module; ``source`` is the YAML path shown in it."""
    spec = derived.spec
    names = {}
    names.update({s: f"q_{s}" for s in derived.q})
    names.update({s: f"x_{s}" for s in derived.x})
    names.update({s: f"f_{s}" for s in derived.f})
    q_in, x_in, f_in = ("q", derived.q), ("x", derived.x), ("f", derived.f)
    row_names = ["h_D_q_0"] + [f"h_D_q_D_{c.name}" for c in spec.coefficients]
    defs = derived.definitions or []
    functions = [
        _function(spec.name, "closure", [x_in, q_in], [("F", derived.closure)], names, defs),
        _function(spec.name, "jacobians", [x_in, q_in],
                  [("J_x", derived.J_x), ("J_q", derived.J_q)], names, defs),
        _function(spec.name, "constraints", [q_in, f_in], [("h", derived.constraints)], names),
        _function(spec.name, "constraint_jacobian", [q_in, f_in],
                  [("h_D_q", derived.constraint_jacobian)], names),
        _function(spec.name, "constraint_rows", [q_in],
                  list(zip(row_names, derived.constraint_rows)), names),
    ]
    if derived.forward is not None:
        functions.append(_function(spec.name, "forward", [q_in], [("x", derived.forward)], names,
                                   defs))
    if derived.drawing is not None:
        functions.append(_function(spec.name, "drawing", [x_in, q_in], [("P", derived.drawing)],
                                   names, defs))
    metadata = {
        "name": spec.name,
        "description": spec.description,
        "joints": list(spec.joints),
        "task": list(spec.task),
        "coefficients": [{"name": c.name, "range": [c.low, c.high], "step": c.step,
                          "fixed": c.fixed} for c in spec.coefficients],
        "eliminate": list(spec.eliminate),
        "has_forward": derived.forward is not None,
        "drawing": ({"points": list(spec.drawing[0]),
                     "links": [list(link) for link in spec.drawing[2]]} if spec.drawing else None),
        "configurations": spec.configurations,
        "limits": {k: list(v) for k, v in spec.limits.items()},
        "workspace": {k: list(v) for k, v in spec.workspace.items()},
        "parameters": spec.parameters,
        **({"orientation": list(spec.orientation)} if spec.orientation else {}),
        **({"velocity_limits": dict(spec.velocity_limits)} if spec.velocity_limits else {}),
        **({"acceleration_limits": dict(spec.acceleration_limits)}
           if spec.acceleration_limits else {}),
    }
    template = f"codegen/templates/{TEMPLATE}"
    body = environment().get_template(TEMPLATE).render(
        robot=spec.name,
        source=source,
        source_sha256=spec.source_sha256,
        metadata=pprint.pformat(metadata, sort_dicts=False, width=96),
        functions=functions,
    )
    return with_header(body, source, template, spec.source_sha256)


def display_path(path: str | os.PathLike, root: str | os.PathLike) -> str:
    """``path`` relative to ``root`` with forward slashes when inside it, else its name."""
    path, root = Path(path).resolve(), Path(root).resolve()
    try:
        return path.relative_to(root).as_posix()
    except ValueError:
        return os.path.basename(path)
