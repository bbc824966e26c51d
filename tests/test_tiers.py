"""A kernel's libraries by level: the quick one first, the optimized one once paid for."""

import numpy as np
import pytest
from conftest import paper_task

import aej
from aej.kernels import compile as kernel_compile
from aej.kernels import rent
from aej.kernels.bundle import PointKernels
from aej.methods.fixed import fixed_point


@pytest.fixture
def two_levels(compiled, tmp_path, monkeypatch):
    """An empty cache, and two levels (the ``compiled`` fixture sets both to -O0)."""
    monkeypatch.setenv("AEJ_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(kernel_compile, "OPTIMIZED", "-O1")
    monkeypatch.setattr(kernel_compile, "QUICK_FROM_S", 0.0)     # small kernels tier too


def _case(model):
    task = paper_task("paper_test2")
    targets = task.path(model).targets[:16]
    q0 = aej.start_posture(task).q
    return fixed_point(model, 1e-10, "position"), targets, q0, model.task_position(q0)


def _library(point, level):
    return kernel_compile._library(point, level)[1]


def test_a_kernel_moves_to_the_optimized_library_once_its_calls_have_paid_for_it(
        model, two_levels, monkeypatch):
    """Interpreted while the quick library builds, then the quick library for as long as
    the optimized build is not paid for, then the optimized one: the same results, bit for
    bit, at every stage, and nothing left to move to at the end."""
    point, targets, q0, x = _case(model)
    f = model.fixed_coefficients()
    reference = PointKernels(point, 16, compile=False)
    expected = reference.run(reference.chunk, q0, f, x, targets)
    monkeypatch.setattr(kernel_compile, "OPTIMIZED_S_PER_INSTRUCTION", 1e9)   # never paid
    said = []
    monkeypatch.setattr(kernel_compile, "ON_BUILD", lambda *told: said.append(told))
    kernels = PointKernels(point, 16)
    assert not kernels.compiled                      # interpreted: the quick build runs
    kernel_compile.wait_all(kernel_compile.pending())
    for _ in range(5):
        out = kernels.run(kernels.chunk, q0, f, x, targets)
        for name in expected:
            np.testing.assert_array_equal(out[name], expected[name])
    swap = kernels.chunk.upgrade
    assert kernels.compiled and swap.tiers.level == "-O0"
    assert swap.tiers.build is None and not _library(point, "-O1").exists()
    monkeypatch.setattr(kernel_compile, "OPTIMIZED_S_PER_INSTRUCTION", 0.0)   # paid at once
    kernels.run(kernels.chunk, q0, f, x, targets)
    assert swap.tiers.build.level == "-O1"
    swap.tiers.build.wait()
    out = kernels.run(kernels.chunk, q0, f, x, targets)
    assert swap.tiers.level == "-O1" and kernels.chunk.upgrade is None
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


def test_a_cached_quick_library_is_loaded_and_no_build_starts_before_it_is_paid_for(
        model, two_levels):
    point, targets, q0, x = _case(model)
    kernel_compile.prebuild([point], wait=False)
    assert kernel_compile._BUILDS[_library(point, "-O0")].level == "-O0"
    kernel_compile.wait_all(kernel_compile.pending())
    PointKernels(point, 16).compiled              # takes the built library
    kernels = PointKernels(point, 16)
    tiers = kernels.chunk.upgrade.tiers
    assert kernels.compiled and tiers.level == "-O0"
    kernels.run(kernels.chunk, q0, model.fixed_coefficients(), x, targets)
    assert tiers.build is None
    before = len(kernel_compile._BUILDS)
    kernel_compile.prebuild([point], wait=False)    # a quick library is enough: nothing built
    assert len(kernel_compile._BUILDS) == before


def test_the_calls_paid_for_are_kept_for_later_runs(model, two_levels, monkeypatch):
    """A run's calls below the optimized level are recorded beside its library at exit; a
    later run goes on from them (here they pay for the build at its first call), and a record
    that is not a plain number counts as none."""
    point, targets, q0, x = _case(model)
    f = model.fixed_coefficients()
    monkeypatch.setattr(kernel_compile, "OPTIMIZED_S_PER_INSTRUCTION", 1e9)
    kernels = PointKernels(point, 16)
    kernel_compile.wait_all(kernel_compile.pending())
    for _ in range(3):
        kernels.run(kernels.chunk, q0, f, x, targets)
    optimized = _library(point, "-O1")
    paid = rent.paid(optimized)
    assert paid > 0
    rent.write_all()                                # what the run leaves at exit
    monkeypatch.setattr(rent, "_PAID", {})          # a later run
    monkeypatch.setattr(rent, "_READ", {})
    monkeypatch.setattr(kernel_compile, "OPTIMIZED_S_PER_INSTRUCTION",
                        paid / point.n_instructions())
    later = PointKernels(point, 16)
    assert rent.paid(optimized) == paid
    later.run(later.chunk, q0, f, x, targets)
    assert later.chunk.upgrade.tiers.build.level == "-O1"
    later.chunk.upgrade.tiers.build.wait()
    record = rent.record(optimized)
    for text in ("nan\n", "-1\n", "1e999\n", "__import__('os')\n", "\xff", "1" * 100):
        record.write_bytes(text.encode("latin-1"))
        assert rent.read(optimized) == 0.0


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
    assert rent.paid(_library(point, "-O1")) == pytest.approx(1.1)


def test_kernels_whose_optimized_builds_are_short_are_built_optimized_at_once(
        model, two_levels, monkeypatch):
    """The quick level is for builds that would keep the compiler threads busy: a set whose
    optimized builds are expected to take less than ``QUICK_FROM_S`` builds at that level
    at once, one that is expected to take longer at the quick one."""
    point, targets, q0, x = _case(model)
    small = fixed_point(model, 1e-9, "position")      # another function of the same size
    assert kernel_compile.price(point) < 1.0
    monkeypatch.setattr(kernel_compile, "QUICK_FROM_S", 1.0)
    kernel_compile.prebuild([point], wait=False)
    kernel_compile.wait_all(kernel_compile.pending())
    assert _library(point, "-O1").exists() and not _library(point, "-O0").exists()
    monkeypatch.setattr(kernel_compile, "QUICK_FROM_S", kernel_compile.price(small) / 2)
    kernel_compile.prebuild([small], wait=False)
    kernel_compile.wait_all(kernel_compile.pending())
    assert _library(small, "-O0").exists() and not _library(small, "-O1").exists()
