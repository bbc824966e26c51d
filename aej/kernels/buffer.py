"""Calling CasADi functions from Python without per-call conversions.

A ``Kernel`` binds numpy arrays to a CasADi function's buffer interface once;
a call copies the inputs in, runs the function, and leaves the outputs in
preallocated arrays (dense, in the shapes the function declares). This costs a
fraction of a microsecond where an ordinary call costs tens. ``Outputs`` gives
a call's results by the names the CasADi function declares.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np


class Outputs(dict):
    """A kernel's results by output name; ``out.q`` is ``out["q"]``."""

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None


class Kernel:
    """A CasADi function bound to fixed numpy input and output buffers."""

    def __init__(self, function: ca.Function):
        self.function = function
        self.name = function.name()
        self.output_names = function.name_out()
        # Asked before each call, and charged its time, where the kernel may move to another
        # form of its function (``aej.kernels.bundle.Rebinder``): it rebinds the kernel.
        self.upgrade = None
        self.inputs = []
        for i in range(function.n_in()):
            if function.nnz_in(i) != function.numel_in(i):
                raise ValueError(f"{self.name}: input {i} must be dense")
            self.inputs.append(np.zeros(function.numel_in(i)))
        self.outputs, self._flat, self._sizes, self._slices = [], [], [], []
        sizes = [function.size_out(i) for i in range(function.n_out())]
        # Every output in one block, so that ``named`` copies them all at once.
        self._block = np.zeros(sum(rows * cols for rows, cols in sizes))
        start = 0
        for i, (rows, cols) in enumerate(sizes):
            if function.nnz_out(i) != rows * cols:
                raise ValueError(f"{self.name}: output {i} must be dense")
            self._sizes.append((rows, cols))
            self._slices.append(slice(start, start + rows * cols))
            flat = self._block[self._slices[-1]]
            start += rows * cols
            self._flat.append(flat)
            # CasADi stores column by column: view the flat buffer as (rows, cols).
            self.outputs.append(flat.reshape(cols, rows).T if cols > 1 else flat)
        self.rebind(function)

    def rebind(self, function: ca.Function) -> None:
        """Evaluate ``function`` from now on: one of the same inputs and outputs (the
        compiled library of the function the kernel was made with), into the same arrays."""
        self.function = function
        self._buffer, self._evaluate = function.buffer()
        for i, array in enumerate(self.inputs):
            self._buffer.set_arg(i, memoryview(array))
        for i, flat in enumerate(self._flat):
            self._buffer.set_res(i, memoryview(flat))

    def __call__(self, *args: np.ndarray) -> list:
        """Evaluate at ``args``; returns the output arrays (overwritten by the next call)."""
        upgrade = self.upgrade
        if upgrade is not None:
            upgrade()
            started = time.perf_counter()
        for array, value in zip(self.inputs, args):
            if getattr(value, "ndim", 1) > 1:
                value = value.ravel(order="F")  # CasADi's column-major layout
            array[:] = value
        self._evaluate()
        if upgrade is not None:
            upgrade.charge(time.perf_counter() - started)
        return self.outputs

    def named(self, *args: np.ndarray) -> Outputs:
        """Evaluate at ``args``; fresh copies of the outputs as 2-D arrays, by name."""
        self(*args)
        block = self._block.copy()
        # Column-major (rows, cols): a vector reshaped as it is, a matrix through its
        # transpose (views, as ``reshape(order="F")`` gives, at a third of its cost).
        return Outputs((name, block[part].reshape(cols, rows).T if rows > 1 and cols > 1
                        else block[part].reshape(rows, cols))
                       for name, part, (rows, cols) in zip(self.output_names, self._slices,
                                                           self._sizes))
