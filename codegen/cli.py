"""``aej-gen``: generate the CasADi model module of each robot file.

Examples:
  aej-gen robots/planar_4p.yaml        # write generated/planar_4p.py
  aej-gen --all                        # every robots/*.yaml
  aej-gen --check                      # exit 1 and list modules not in step with robots/
  aej-gen robots/my_arm.yaml --out /tmp/models
  aej-gen --from-urdf arm.urdf --base base_link --tip tool0 --out robots/arm.yaml
  aej-gen --from-urdf arm.urdf --base base_link --tip tool0 --task pose --out robots/arm_pose.yaml
  aej-gen --emit c --out build/planar_4p robots/planar_4p.yaml   # C library and example
"""

from __future__ import annotations

import argparse
import difflib
import os
import sys
from pathlib import Path

from aej import projects, resources
from aej.atomic import write_text
from aej.errors import AejError, SpecError
from aej.provenance import plain_path

from .derive import derive
from .render import display_path, render
from .spec import load_spec
from .starter import starter_task_yaml
from .urdf import plain_name, starter_yaml
from .verify import evaluate_at_home

PROJECT_ROOT = resources.data_root()


def generate(path: str | os.PathLike, evaluate: bool = False,
             out_dir: str | os.PathLike | None = None) -> tuple[str, str]:
    """``(name, source text)`` of the generated module for the robot file at ``path``, to be
    written in ``out_dir`` (default: the robot file's project's ``generated/``).

    The module's header names the robot file relative to the project that holds ``out_dir``
    where the file is inside it (``robots/arm.yaml``: the project may move), else by its
    absolute path. With ``evaluate`` the module is built and evaluated at the robot's home
    first."""
    project = Path(out_dir or projects.models_dir(path)).resolve().parent
    shown = display_path(path, project)
    if not Path(path).resolve().is_relative_to(project):
        shown = os.path.abspath(path)
    if not plain_path(shown):
        raise SpecError(f"{os.fspath(path)!r}: a robot file's path must be plain printable "
                        f"text (no control characters or backquotes): it is written into the "
                        f"generated module's header")
    spec = load_spec(path)
    text = render(derive(spec), shown)
    if evaluate:
        evaluate_at_home(text, spec, os.fspath(path))
    return spec.name, text


def robot_files(directory: str | os.PathLike | None = None) -> list[Path]:
    return sorted(Path(directory or resources.robots_dir()).glob("*.yaml"))


def check(files: list[Path], out_dir: str | os.PathLike | None = None,
          orphans: bool = True) -> list[str]:
    """Names of modules that differ from what ``files`` generate, with reasons: in ``out_dir``,
    else each in its robot file's project; with ``orphans``, also the modules of ``out_dir``
    that no robot file generates."""
    stale, expected = [], set()
    for path in files:
        name, text = generate(path, out_dir=out_dir)
        expected.add(f"{name}.py")
        target = Path(out_dir or projects.models_dir(path)) / f"{name}.py"
        if not target.exists():
            stale.append(f"{target.name}: missing (from {display_path(path, PROJECT_ROOT)})")
            continue
        try:
            current = target.read_bytes().decode("utf-8")
        except UnicodeDecodeError:
            stale.append(f"{target.name}: not UTF-8 text (not aej-gen's output)")
            continue
        except OSError as exc:
            stale.append(f"{target.name}: cannot be read ({exc.strerror})")
            continue
        if current != text:
            changed = sum(1 for line in difflib.unified_diff(current.splitlines(), text.splitlines())
                          if line[:1] in "+-" and line[:3] not in ("+++", "---"))
            stale.append(f"{target.name}: out of date with {display_path(path, PROJECT_ROOT)} "
                         f"({changed} lines differ)")
    for orphan in sorted(Path(out_dir).glob("*.py")) if out_dir and orphans else ():
        if orphan.name not in expected and orphan.name != "__init__.py":
            stale.append(f"{orphan.name}: no robot file generates it")
    return stale


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="aej-gen", description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n", 2)[2], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("robots", nargs="*", type=Path, help="robot YAML files")
    p.add_argument("--all", action="store_true", help="every robots/*.yaml of the project")
    p.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 and list the modules that are stale")
    p.add_argument("--out", type=Path, default=None,
                   help="directory for the modules (default: generated/ in the robot file's "
                        "project: the folder holding its robots/ folder, else its own "
                        "folder); with --from-urdf, the robot file to write (default: print "
                        "it), and a starter task beside it")
    p.add_argument("--emit", choices=("python", "c"), default="python",
                   help="python: the model module (default); c: a self-contained C99 library "
                        "of the model and its point solvers, with an example program, in --out")
    p.add_argument("--task-file", type=Path, default=None, metavar="FILE",
                   help="--emit c: build the solvers with this task file's solver settings "
                        "(tolerance, max_iterations, solver.adaptive; default: the package's)")
    p.add_argument("--force", action="store_true",
                   help="--emit c: replace the files of an earlier export in --out (refused "
                        "otherwise)")
    p.add_argument("--from-urdf", type=Path, default=None, metavar="FILE",
                   help="write a robot file that works as it is for the chain of FILE from "
                        "--base to --tip (home, constraints, coefficients and eliminated "
                        "joints by the principle of codegen/design.py)")
    p.add_argument("--base", default=None, help="--from-urdf: the base link")
    p.add_argument("--tip", default=None, help="--from-urdf: the tip link")
    p.add_argument("--task", choices=("position", "pose"), default="position",
                   help="--from-urdf: the tip's position (default) or its pose (position and "
                        "orientation relative to home)")
    return p


def emit_c(files: list[Path], out: str | os.PathLike | None, force: bool = False,
           task_file: Path | None = None) -> int:
    """The C library of each robot file, in ``out`` (the runtime's kernels, from the model as
    generated now: this mode alone loads CasADi's runtime side), its solvers built with
    ``task_file``'s solver settings where one is given."""
    from aej.export import export_c
    from aej.model import Model, module_of
    from aej.tasks import load_task

    if out is None:
        raise SpecError("--emit c needs --out DIR")
    settings = load_task(task_file).settings if task_file is not None else None
    for path in files:
        name, text = generate(path, evaluate=True)      # codegen's own output, just rendered
        directory = Path(out) / name if len(files) > 1 else Path(out)
        written = export_c(Model(module_of(text, name, os.fspath(path))), directory,
                           settings, force=force)
        print(f"wrote {', '.join(written)} in {directory}")
    if task_file is None:
        print("the solvers have the package's settings; --task-file TASK gives them a task's "
              "(its tolerance, max_iterations and solver.adaptive)")
    return 0


def from_urdf(args: argparse.Namespace) -> int:
    if not (args.base and args.tip):
        raise SpecError("--from-urdf needs --base LINK and --tip LINK")
    shown = os.fspath(args.from_urdf)
    if args.out is not None:
        shown = os.path.relpath(os.path.abspath(args.from_urdf),
                                os.path.dirname(os.path.abspath(args.out)))
    if args.out is not None and os.path.lexists(args.out):
        raise SpecError(f"--out {args.out}: exists; aej-gen does not overwrite a robot file")
    name = None
    if args.out is not None:
        name = plain_name(Path(args.out).stem)
        if name != Path(args.out).stem:
            raise SpecError(f"--out {args.out}: the file's name is the robot's name, which is "
                            f"made of ASCII letters, digits and _, starting with a letter "
                            f"(for instance robots/{name}.yaml)")
    text, design, tip, name = starter_yaml(args.from_urdf, args.base, args.tip, shown,
                                           args.task, name)
    where = (f"home: task CI {design.home_ci:.4f}, CI of S {design.best_ci:.4f}; tip at "
             f"({', '.join(f'{v:.4f}' for v in tip)}) in {args.base}")
    if args.out is None:
        print(text, end="")
        print(where, file=sys.stderr)
        return 0
    write_text(args.out, text)
    print(f"wrote {_shown(args.out)}")
    print(where)
    task_path = projects.project_of(args.out) / "tasks" / f"{name}_circle.yaml"
    if os.path.lexists(task_path):
        print(f"{_shown(task_path)} exists: left as it is")
    else:
        task_text, radius = starter_task_yaml(name, tip, 3 if args.task == "pose" else 0)
        write_text(task_path, task_text)
        print(f"wrote {_shown(task_path)}: a {radius:g} m circle through the tip at home")
    print(f"next: aej-gen {_shown(args.out)} && aej-run {_shown(task_path)} "
          f"--method pinv,nullspace,adaptive")
    return 0


def _shown(path):
    """``path`` relative to the current folder where it is inside it, for messages."""
    relative = os.path.relpath(os.path.abspath(path))
    return relative if not relative.startswith("..") else os.path.abspath(path)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    out_dir = args.out
    try:
        if args.from_urdf is not None:
            return from_urdf(args)
        files = list(args.robots)
        if args.all or (args.check and not files):
            files = robot_files()
            out_dir = out_dir or resources.generated_dir()
        if not files:
            raise SpecError("aej-gen: name robot files, or use --all or --check")
        for path in files:
            if not Path(path).is_file():
                shown = os.fspath(path) if plain_path(os.fspath(path)) else repr(os.fspath(path))
                raise SpecError(f"{shown}: no such robot file")
        if out_dir is not None and Path(out_dir).exists() and not Path(out_dir).is_dir():
            raise SpecError(f"--out {out_dir}: not a directory")
        if args.emit == "c":
            return emit_c(files, args.out, args.force, args.task_file)
        if args.check:
            stale = check(files, out_dir, orphans=args.all or not args.robots)
            for line in stale:
                print(f"stale: {line}")
            if stale:
                print(f"{len(stale)} generated module(s) stale; run `aej-gen --all`", file=sys.stderr)
                return 1
            print(f"{len(files)} generated module(s) in step")
            return 0
        for path in files:
            name, text = generate(path, evaluate=True, out_dir=out_dir)
            folder = Path(out_dir or projects.models_dir(path))
            target = folder / f"{name}.py"
            try:
                write_text(target, text)
            except OSError as exc:
                raise SpecError(f"{'--out ' if out_dir else ''}{folder}: cannot write "
                                f"{target.name}: {exc.strerror}") from None
            print(f"wrote {display_path(target, Path.cwd())}")
        return 0
    except AejError as exc:
        print(f"aej-gen: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("aej-gen: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
