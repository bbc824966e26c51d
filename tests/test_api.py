"""The public Python interface and the registries (the docs' examples: tests/test_docs.py)."""

import subprocess
import sys

import numpy as np
import pytest

import aej
from aej.driver import follow
from aej.errors import SpecError
from aej.methods import registry
from aej.methods.base import Method, PointResult

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def test_every_public_name_resolves():
    for name in aej.__all__:
        assert getattr(aej, name) is not None, name
    with pytest.raises(AttributeError):
        aej.no_such_thing  # noqa: B018


def test_every_public_function_and_method_has_types_and_a_docstring():
    """The API reference is written from these: every argument and return of the functions
    of ``aej.__all__`` and of the public methods of its classes is annotated, and each has
    a docstring."""
    import inspect

    missing = []
    for name in aej.__all__:
        obj = getattr(aej, name)
        if inspect.isfunction(obj):
            functions = [(name, obj)]
        elif inspect.isclass(obj):
            functions = [(f"{name}.{m}", f) for m, f in vars(obj).items()
                         if inspect.isfunction(f) and not m.startswith("_")]
        else:
            continue
        for label, function in functions:
            signature = inspect.signature(function)
            missing += [f"{label}({p.name})" for p in signature.parameters.values()
                        if p.name not in ("self", "cls") and p.annotation is p.empty
                        and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
            if signature.return_annotation is signature.empty:
                missing.append(f"{label}: its return")
            if not inspect.getdoc(function):
                missing.append(f"{label}: a docstring")
    assert not missing, missing


def test_a_task_built_in_code_with_an_array_of_targets(model):
    angles = np.linspace(0, np.pi / 4, 40)
    targets = np.c_[0.5325 + 0.5 * np.cos(angles), 0.8 + 0.5 * np.sin(angles)]
    task = aej.Task(model, targets=targets, initial={"d1": 1.065, "d4": 0.0},
                    solver={"method": "fixed,adaptive", "tolerance": 1e-10})
    assert task.methods == ["fixed", "adaptive"]
    for method in task.methods:
        result = aej.solve(task, method)
        assert result.complete, result.failure
        for target, q in zip(targets, result.joints):
            assert np.linalg.norm(model.closure(target, q)) <= 1e-9
    with pytest.raises(SpecError, match="targets have 3 columns"):
        aej.solve(aej.Task(model, targets=np.ones((4, 3)), initial={"d1": 1.0}), "fixed")


def test_a_task_built_in_code_is_checked_like_a_file(model):
    path = {"kind": "circle", "center": [0.5, 0.8], "radius": -1, "laps": 1, "points": 10}
    with pytest.raises(SpecError, match="mine: path.radius: must be greater than 0.0"):
        aej.solve(aej.Task(model, path=path, name="mine"), "fixed")
    with pytest.raises(SpecError, match="solver.adaptive.lookahed: unknown key"):
        aej.Task(model, path=path, solver={"adaptive": {"lookahed": 3}})


def test_a_method_is_added_by_registering_it(model, monkeypatch):
    monkeypatch.setattr(registry, "_METHODS", dict(registry._METHODS))

    @registry.register("stand-still")
    class StandStill(Method):
        def solve_points(self, q, x, k, f_previous):
            return [PointResult(q, x, f_previous, 0.5, 0)]

    assert "stand-still" in aej.method_names()
    task = aej.Task(model, targets=[[0.5325 + 0.5, 0.8]] * 3, initial={"d1": 1.065, "d4": 0.0},
                    solver={"method": "stand-still"})
    result = aej.solve(task)
    assert result.method == "stand-still" and result.solved == 3 and result.gci == 0.5


def test_a_bug_in_a_method_surfaces_as_a_bug(model):
    class Broken(Method):
        name = "broken"

        def solve_points(self, q, x, k, f_previous):
            return self.kernels.run()  # there are no kernels: a programming error

    targets = np.array([[1.0325, 0.8], [1.03, 0.81]])
    q0 = aej.start_posture(aej.Task(model, targets=targets, initial={"d1": 1.065, "d4": 0.0})).q
    with pytest.raises(AttributeError):
        follow(model, Broken(model, aej.SolverSettings()), targets, q0)


def test_plotting_never_touches_the_backend(tmp_path):
    script = (
        "import matplotlib; matplotlib.use('svg')\n"
        "import aej, aej.plots, aej.cli\n"
        "import matplotlib.pyplot as plt\n"
        "task = aej.Task('planar_4p', targets=[[1.0325, 0.8], [1.03, 0.81]],"
        " initial={'d1': 1.065, 'd4': 0.0})\n"
        "result = aej.solve(task, 'fixed')\n"
        "fig, axes = plt.subplots(1, 2)\n"
        "aej.plot_ci(result, axes[0]); aej.plot_path(result, axes[1])\n"
        "assert len(axes[0].lines) == 1\n"
        "assert matplotlib.get_backend() == 'svg', matplotlib.get_backend()\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]


def test_every_option_is_in_the_task_file_reference(capsys):
    from aej import cli
    from aej.methods import SolverSettings, option_sections
    from aej.options import options_of

    names = [n for n, _, _ in options_of(SolverSettings)]
    for cls in option_sections().values():
        names += [n for n, _, _ in options_of(cls)]
    page = (ROOT / "docs" / "reference" / "task-file.md").read_text()
    missing = [n for n in names if f"{n}:" not in page]
    assert not missing
    assert cli.main(["options"]) == 0
    printed = capsys.readouterr().out
    assert all(f"{n} (" in printed for n in names)


def test_a_script_that_starts_dask_workers_unguarded_gets_a_clear_error(tmp_path):
    script = tmp_path / "unguarded.py"
    script.write_text(
        "import aej\n"
        "task = aej.Task('planar_4p', path={'kind': 'circle', 'center': [0.5325, 0.8],"
        " 'radius': 0.5, 'laps': 1, 'points': 20}, initial={'d1': 1.065, 'd4': 0.0})\n"
        "try:\n"
        "    aej.solve(task, 'fixed-search')\n"
        "except aej.SpecError as exc:\n"
        "    print('refused:', exc)\n")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)
    refusals = [line for line in done.stdout.splitlines() if line.startswith("refused:")]
    assert refusals and 'under `if __name__ == "__main__":`' in refusals[0]


def test_a_robot_outside_the_project_loads_from_its_own_models(tmp_path, monkeypatch, root):
    from codegen import cli as gen_cli
    monkeypatch.setenv("HOME", str(tmp_path))
    arms = tmp_path / "arms"
    arms.mkdir()
    (arms / "arm.yaml").write_text((root / "robots" / "planar_3r.yaml").read_text()
                                   .replace("name: planar_3r", "name: arm"))
    assert gen_cli.main([str(arms / "arm.yaml"), "--out", str(arms / "models")]) == 0
    model = aej.load_robot("~/arms/arm.yaml", "~/arms/models")     # '~' is the home folder
    q = model.configurations["home"]
    np.testing.assert_allclose(model.task_position(q),
                               aej.load_robot("planar_3r").task_position(q), atol=1e-15)


def test_a_method_widened_after_a_stop_runs_the_path_again(model, monkeypatch):
    """A method whose run stops may offer a variant to follow the path again (``widened``):
    the result is the last run's, the earlier stop is in the summary, and the time counts
    both runs."""
    from aej.errors import PointFailure
    from aej.limits import OUTSIDE

    monkeypatch.setattr(registry, "_METHODS", dict(registry._METHODS))

    @registry.register("stops-once")
    class StopsOnce(Method):
        first = True

        def solve_points(self, q, x, k, f_previous):
            if self.first and k == 2:
                raise PointFailure(f"{OUTSIDE}: a made-up stop", q, 0)
            return [PointResult(q, x, f_previous, 0.5, 0)]

        def widened(self, failure):
            if not self.first:
                return None
            again = StopsOnce(self.model, self.settings)
            again.first = False
            return again

    task = aej.Task(model, targets=[[0.5325 + 0.5, 0.8]] * 4, initial={"d1": 1.065, "d4": 0.0},
                    solver={"method": "stops-once"})
    result = aej.solve(task)
    assert result.solved == 4 and result.failure is None
    (before,) = result.summary["runs_again"]
    assert before["stopped_at"] == 2 and before["reason"].startswith(OUTSIDE)
    assert result.summary["time_per_point_s"] * 4 >= before["elapsed_s"]


def test_adaptive_slows_its_self_motion_where_a_run_is_stranded(model, root):
    """adaptive's variant after a stop at a target a posture inside the limits reaches, not
    from the robot's: the self-motion three quarters as fast, down to 0.5; none after a stop
    with another reason. On the paper's rectangle with the package defaults from a start a few
    hundredths off Fig. 4's posture (a seeded start within 0.05: the first run stops at point
    1530), the run again at speed 1.5 is whole, and the summary says so."""
    from aej.limits import REACHED_ELSEWHERE
    from aej.methods import make_method

    stop = {"point": 3, "reason": f"not reached with the adaptive kernel; {REACHED_ELSEWHERE}"}
    method = make_method("adaptive", model, aej.SolverSettings(compile=False))
    speeds = []
    while (method := method.widened(stop)) is not None:
        speeds.append(method.steering.speed)
    assert speeds == [1.5, 1.125, 0.84375, 0.6328125, 0.5]
    paper = aej.load_task(root / "tasks" / "paper_test1.yaml")
    defaults = paper.with_settings(method_options={}, compile=False).with_initial(
        {"d1": 1.0235649167143623, "d4": -0.02631894934039003})
    result = aej.solve(defaults, "adaptive")
    assert result.complete
    (before,) = result.summary["runs_again"]
    assert before["stopped_at"] == 1530 and before["method"] is None
    assert REACHED_ELSEWHERE in before["reason"]
    assert result.summary["run_kept"] == "the self-motion at speed 1.5"


def test_adaptive_widens_its_near_limit_barrier_a_tenth_at_a_time(model):
    """adaptive's variant after a stop at the joint limits: the barrier 0.1 wider, up to
    0.45, and none after another stop, with the full barrier or with the barrier off."""
    from aej.limits import OUTSIDE
    from aej.methods import make_method

    stop = {"point": 3, "reason": f"{OUTSIDE}: d3 = 2.1, above its upper limit 2"}
    interpreted = aej.SolverSettings(compile=False)      # no kernel builds for a variant
    method = make_method("adaptive", model, interpreted)
    margins = []
    while (method := method.widened(stop)) is not None:
        margins.append(method.options.steer_limit_margin)
    assert margins == [0.2, 0.3, 0.4, 0.45]
    adaptive = make_method("adaptive", model, interpreted)
    assert adaptive.widened({"point": 3, "reason": "no convergence"}) is None
    for options in ({"steer_limits": True}, {"steer_limit_margin": 0.0}):
        settings = aej.Task(model, targets=[[1.0325, 0.8]],
                            solver={"adaptive": options, "compile": False}).settings
        assert make_method("adaptive", model, settings).widened(stop) is None
