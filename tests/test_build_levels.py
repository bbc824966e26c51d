"""A kernel's libraries by level: the quick one first, the optimized one once its calls have
taken as long as its build, or built in the background once the command has its answer."""

import os

import numpy as np
import pytest
from conftest import paper_task

import aej
from aej.kernels import compile as kernel_compile
from aej.kernels import background
from aej.kernels.bundle import PointKernels
from aej.methods.fixed import fixed_point


@pytest.fixture
def two_levels(compiled, tmp_path, monkeypatch):
    """An empty cache, and two levels (the ``compiled`` fixture sets both to -O0)."""
    monkeypatch.setenv("AEJ_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(kernel_compile, "OPTIMIZED", "-O1")
    monkeypatch.setattr(kernel_compile, "QUICK_FROM_S", 0.0)     # small kernels start quick too
    monkeypatch.setattr(kernel_compile, "_BELOW", {})            # this test's kernels only
    monkeypatch.setattr(kernel_compile, "_SLOW_S", {})


def _case(model):
    task = paper_task("paper_test2")
    targets = task.path(model).targets[:16]
    q0 = aej.start_posture(task).q
    return fixed_point(model, 1e-10, "position"), targets, q0, model.task_position(q0)


def _library(point, level):
    return kernel_compile._library(point, level)[1]


def test_a_kernel_moves_to_the_optimized_library_once_its_calls_outlast_its_build(
        model, two_levels, monkeypatch):
    """Interpreted while the quick library builds, then the quick library for as long as
    the optimized build has not been outlasted, then the optimized one: the same results, bit for
    bit, at every stage, and nothing left to move to at the end."""
    point, targets, q0, x = _case(model)
    f = model.fixed_coefficients()
    reference = PointKernels(point, 16, compile=False)
    expected = reference.run(reference.chunk, q0, f, x, targets)
    monkeypatch.setattr(kernel_compile, "OPTIMIZED_S_PER_INSTRUCTION", 1e9)   # never outlasted
    said = []
    monkeypatch.setattr(kernel_compile.BUILDS, "on_start", lambda *told: said.append(told))
    kernels = PointKernels(point, 16)
    assert not kernels.compiled                      # interpreted: the quick build runs
    kernel_compile.wait_all(kernel_compile.pending())
    for _ in range(5):
        out = kernels.run(kernels.chunk, q0, f, x, targets)
        for name in expected:
            np.testing.assert_array_equal(out[name], expected[name])
    rebinder = kernels.chunk.upgrade
    assert kernels.compiled and rebinder.upgrade.level == "-O0"
    assert rebinder.upgrade.build is None and not _library(point, "-O1").exists()
    monkeypatch.setattr(kernel_compile, "OPTIMIZED_S_PER_INSTRUCTION", 0.0)   # outlasted at once
    kernels.run(kernels.chunk, q0, f, x, targets)
    assert rebinder.upgrade.build.level == "-O1"
    rebinder.upgrade.build.wait()
    out = kernels.run(kernels.chunk, q0, f, x, targets)
    assert rebinder.upgrade.level == "-O1" and kernels.chunk.upgrade is None
    assert said == [(point.name(), "-O0", False), (point.name(), "-O1", True)]   # the upgrade
    assert kernels.single.upgrade is None            # every kernel of the function moved
    for name in expected:
        np.testing.assert_array_equal(out[name], expected[name])
    again = PointKernels(point, 16)                   # the optimized library is cached now
    assert again.compiled and again.chunk.upgrade is None and not kernel_compile.pending()


def test_a_kernel_waited_for_is_built_optimized_only(model, two_levels):
    point, targets, q0, x = _case(model)
    kernels = PointKernels(point, 16, wait=True)
    assert kernels.compiled and kernels.chunk.upgrade is None
    assert _library(point, "-O1").exists() and not _library(point, "-O0").exists()


def test_a_cached_quick_library_is_loaded_and_no_build_starts_before_its_calls_outlast_it(
        model, two_levels):
    point, targets, q0, x = _case(model)
    kernel_compile.prebuild([point], wait=False)
    assert kernel_compile.BUILDS.by_library[_library(point, "-O0")].level == "-O0"
    kernel_compile.wait_all(kernel_compile.pending())
    PointKernels(point, 16).compiled              # takes the built library
    kernels = PointKernels(point, 16)
    upgrade = kernels.chunk.upgrade.upgrade
    assert kernels.compiled and upgrade.level == "-O0"
    kernels.run(kernels.chunk, q0, model.fixed_coefficients(), x, targets)
    assert upgrade.build is None
    before = len(kernel_compile.BUILDS.by_library)
    kernel_compile.prebuild([point], wait=False)    # a quick library is enough: nothing built
    assert len(kernel_compile.BUILDS.by_library) == before


def test_what_ran_below_the_optimized_level_is_built_optimized_in_the_background(
        model, two_levels, monkeypatch):
    """Once a command has its answer, the optimized builds of the kernels that ran at the
    quick level (and of those still building) go to a process of their own: it builds them
    into the cache, each with its digest, removes its folder and markers, and a later run's
    kernel loads the optimized library at once, with the same results bit for bit. A library
    the cache holds, or one another background build is making, is not handed over."""
    point, targets, q0, x = _case(model)
    other = fixed_point(model, 1e-9, "position")
    f = model.fixed_coefficients()
    monkeypatch.setattr(kernel_compile, "OPTIMIZED_S_PER_INSTRUCTION", 1e9)   # never outlasted
    kernels = PointKernels(point, 16)
    kernel_compile.wait_all(kernel_compile.pending())
    quick = kernels.run(kernels.chunk, q0, f, x, targets)
    assert kernels.chunk.upgrade.upgrade.level == "-O0"
    PointKernels(other, 16)                            # still building at the end
    assert kernel_compile.pending()
    handed = kernel_compile.optimize_later()
    assert not kernel_compile.pending()                # this process's builds stopped
    assert handed.names == [point.name(), other.name()]          # the larger first
    assert handed.process.wait(timeout=240) == 0
    cache = _library(point, "-O1").parent
    for function in (point, other):
        library = _library(function, "-O1")
        assert kernel_compile.checked_bytes(library) is not None
        assert not background.marker(library).exists()
    assert not list(cache.glob(".background-*"))
    later = PointKernels(point, 16)
    assert later.compiled and later.chunk.upgrade is None
    out = later.run(later.chunk, q0, f, x, targets)
    for name in quick:
        np.testing.assert_array_equal(out[name], quick[name])
    assert kernel_compile.optimize_later() is None      # nothing below the level now
    third = fixed_point(model, 1e-8, "position")
    library = _library(third, "-O1")
    stale, fresh = cache / ".background-stale", cache / ".background-fresh"
    stale.mkdir()
    fresh.mkdir()
    os.utime(stale, (0, 0))                                   # a killed build's, long ago
    background.marker(library).write_text(f"{os.getpid()}")   # a live builder's marker
    assert background.hand_over([(third, library, "-O1")]) is None
    background.marker(library).write_text("999999999")        # a dead one's: handed over
    handed = background.hand_over([(third, library, "-O1")])
    assert handed is not None and handed.process.wait(timeout=240) == 0
    assert not stale.exists() and fresh.exists()              # the stale folder swept


def test_a_function_waited_for_takes_the_quick_library_until_its_charged_calls_pay(
        model, two_levels, monkeypatch):
    """``compile_function`` without ``optimized`` (``optimal``'s Hessian, which IPOPT calls):
    the quick library, until the seconds its caller charges reach the optimized build's
    price; then the optimized one."""
    point, targets, q0, x = _case(model)
    monkeypatch.setattr(kernel_compile, "OPTIMIZED_S_PER_INSTRUCTION",
                        1.0 / point.n_instructions())
    native, compiled = kernel_compile.compile_function(point, optimized=False)
    assert compiled and _library(point, "-O0").exists() and not _library(point, "-O1").exists()
    kernel_compile.charge(point, 0.4)
    kernel_compile.compile_function(point, optimized=False)
    assert not _library(point, "-O1").exists()        # 0.4 s of a price of 1 s
    kernel_compile.charge(point, 0.7)
    optimized, compiled = kernel_compile.compile_function(point, optimized=False)
    assert compiled and _library(point, "-O1").exists()
    f = model.fixed_coefficients()
    for a, b in zip(native(q0, f, x, targets[0]), optimized(q0, f, x, targets[0])):
        np.testing.assert_array_equal(np.array(a), np.array(b))
    kernel_compile.charge(point, 5.0)                  # built: nothing more is counted
    assert kernel_compile._SLOW_S[_library(point, "-O1")] == pytest.approx(1.1)


def test_kernels_whose_optimized_builds_are_short_are_built_optimized_at_once(
        model, two_levels, monkeypatch):
    """The quick level is for builds that would keep the compiler threads busy: a set whose
    optimized builds are expected to take less than ``QUICK_FROM_S`` builds at that level
    at once, one that is expected to take longer at the quick one."""
    point, targets, q0, x = _case(model)
    small = fixed_point(model, 1e-9, "position")      # another function of the same size
    assert kernel_compile.expected_build_s(point) < 1.0
    monkeypatch.setattr(kernel_compile, "QUICK_FROM_S", 1.0)
    kernel_compile.prebuild([point], wait=False)
    kernel_compile.wait_all(kernel_compile.pending())
    assert _library(point, "-O1").exists() and not _library(point, "-O0").exists()
    monkeypatch.setattr(kernel_compile, "QUICK_FROM_S", kernel_compile.expected_build_s(small) / 2)
    kernel_compile.prebuild([small], wait=False)
    kernel_compile.wait_all(kernel_compile.pending())
    assert _library(small, "-O0").exists() and not _library(small, "-O1").exists()


def test_a_background_build_that_cannot_start_leaves_the_command_as_it_was(
        model, two_levels, monkeypatch):
    """Where the cache cannot take the build's folder (a full disk, say), nothing is handed
    over and nothing is raised: the command's answer stands, a later run builds the kernel."""
    point, targets, q0, x = _case(model)
    monkeypatch.setattr(kernel_compile, "OPTIMIZED_S_PER_INSTRUCTION", 1e9)   # never outlasted
    kernels = PointKernels(point, 16)
    kernel_compile.wait_all(kernel_compile.pending())
    kernels.run(kernels.chunk, q0, model.fixed_coefficients(), x, targets)

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(background.tempfile, "mkdtemp", full)
    assert kernel_compile.optimize_later() is None
    assert kernel_compile.checked_bytes(_library(point, "-O1")) is None
