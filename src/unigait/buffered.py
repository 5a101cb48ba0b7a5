"""A CasADi Function called in place on numpy arrays of its own (CasADi's ``FunctionBuffer``).

``f(*args)`` from Python converts every numpy input to a DM and every output back: about 30 ns an
entry, 180 us for the dynamic step's 5917 rows, where their evaluation takes about 110 us.
``Buffered(f)(*args)`` copies the inputs into arrays the buffer reads and returns the arrays it
wrote, with no conversion.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


class Buffered:
    """``f`` (dense inputs and outputs) on fixed arrays.  ``ins`` / ``outs``: each input's and
    output's array, shaped as ``f``'s (rows, cols), column-major, as CasADi stores them;
    a call fills ``ins`` from its arguments (anything ``np.asarray`` takes, of the input's size)
    and returns ``outs``, which the next call overwrites; ``run`` evaluates at ``ins`` as they
    are (written in place)."""

    def __init__(self, f: ca.Function):
        for kind, n, sp in (("input", f.n_in(), f.sparsity_in), ("output", f.n_out(), f.sparsity_out)):
            for i in range(n):
                if not sp(i).is_dense():
                    raise ValueError(f"Buffered: {f.name()}'s {kind} {i} is sparse; only dense ones are kept")
        self.f = f  # the buffer reads the Function: both live as long as this object
        self._flat_in = [np.zeros(f.numel_in(i)) for i in range(f.n_in())]
        self._flat_out = [np.zeros(f.numel_out(i)) for i in range(f.n_out())]
        self._buf, self._run = f.buffer()
        for i, a in enumerate(self._flat_in):
            if a.size:  # (an empty input, as p without parameters, takes no buffer)
                self._buf.set_arg(i, memoryview(a))
        for i, a in enumerate(self._flat_out):
            if a.size:
                self._buf.set_res(i, memoryview(a))
        self.ins = [a.reshape(f.size_in(i), order="F") for i, a in enumerate(self._flat_in)]  # views
        self.outs = [a.reshape(f.size_out(i), order="F") for i, a in enumerate(self._flat_out)]

    def __call__(self, *args) -> list[np.ndarray]:
        if len(args) != len(self._flat_in):
            raise TypeError(f"{self.f.name()} takes {len(self._flat_in)} inputs, not {len(args)}")
        for i, (a, v) in enumerate(zip(self._flat_in, args)):
            v = np.asarray(v, dtype=float)
            if v.size != a.size:
                raise ValueError(f"{self.f.name()}'s input {i} has {a.size} entries, not {v.size}")
            a[:] = v.ravel(order="F")
        return self.run()

    def run(self) -> list[np.ndarray]:
        """Evaluate at what ``ins`` hold now (filled in place by the caller); ``outs``."""
        self._run()
        return self.outs
