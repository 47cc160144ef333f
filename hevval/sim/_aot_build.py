"""``python -m hevval.sim._aot_build OUTDIR NAME``: compile the step loop with numba.pycc.

Run by :func:`hevval.sim.aot.build` in a subprocess, so that a missing
compiler or a numba without pycc costs the caller an error message, not its
process.  The signature is the one :func:`hevval.sim.simulate._run_compiled`
calls: the parameter vector, the tables of :class:`hevval.sim.simulate.SimSetup`
(C-contiguous float64; the 2-D ones are the maps), the three per-step cycle
arrays, the step count and decimation, the record and the accumulators.
"""

from __future__ import annotations

import sys
import warnings

from hevval.sim.layout import TABLE_NAMES, TABLE_NDIM  # noqa: F401  (the tables, in the loop's argument order)
from hevval.sim.spec import loop_signature


def arguments() -> tuple[str, ...]:
    """The loop's argument names, in order: the parameter vector, the tables, the cycle arrays,
    the step count and decimation, the record and the accumulators."""
    return ("P", *TABLE_NAMES, "cyc_v", "ref_v", "ref_a", "n_steps", "decim", "rec", "S")


def signature() -> str:
    """The loop's compiled signature: the JIT's own (:func:`hevval.sim.spec.loop_signature`)."""
    return loop_signature()


def host_cpu() -> str:
    """The CPU the JIT would compile for (the module is built per machine, like numba's cache)."""
    from llvmlite import binding

    return binding.get_host_cpu_name()


def entry():
    """The exported function: a call of the JIT dispatcher :func:`hevval.sim.loop.run_loop`
    with the loop's arguments (:func:`arguments`).

    pycc compiles what it exports with its own default flags, but a dispatcher it calls is
    compiled with that dispatcher's options, as the JIT compiles it (``fastmath``,
    ``error_model="numpy"``, no NRT: :mod:`hevval.sim._jit`).  So the module holds the same
    loop as the JIT without reaching into pycc's internals; the entry only passes the
    arguments on.  It is written out from the argument names because numba compiles a
    ``*args`` function against one tuple argument, not against the loop's signature.
    """
    from hevval.sim import loop

    args = ", ".join(arguments())
    namespace = {"_loop": loop.run_loop}
    exec(compile(f"def run_loop({args}):\n    return _loop({args})\n", "<hevval aot entry>", "exec"), namespace)
    return namespace["run_loop"]


def main(outdir: str, name: str) -> int:
    warnings.simplefilter("ignore")  # pycc's pending-deprecation notice is not the caller's business
    from numba.pycc import CC

    cc = CC(name)
    cc.output_dir = outdir
    cc.verbose = False
    cc.target_cpu = host_cpu()
    cc.use_nrt = False  # the loop allocates nothing; pycc's documented switch, as the JIT's ``_nrt=False``
    cc.export("run_loop", signature())(entry())
    cc.compile()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
