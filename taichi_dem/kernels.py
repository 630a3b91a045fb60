"""Kernel signatures from one declaration.

Every array a step kernel takes is declared once, in :data:`ARRAYS` (name and element type,
in terms of a structure's float type and history width). :func:`make_kernel` writes a
``@ti.kernel`` whose parameters are the scalars it is given followed by these arrays, which
it hands to a ``@ti.func`` body as one :class:`~taichi_dem.arrays.Bundle` ``d`` (so a body
reads ``d.kin[i]``, ``d.prm[k]``). The kernel's source is generated (Taichi compiles a
kernel from its source text, which is registered with :mod:`linecache` under a name of its
own), so adding an array is one line here and one where it is allocated, not four typed-out
signatures. :func:`graph_args` gives the symbolic arguments of a compute graph of a kernel.
"""

from __future__ import annotations

import inspect
import itertools
import linecache
import warnings
from collections.abc import Callable
from typing import Any

import taichi as ti

from .arrays import N_KIN, N_PROP, N_QMAT, Bundle

#: the step kernels' arrays in argument order: name -> (vector width or 0 for scalars,
#: element kind 'real' or 'int', ndim); 'hist' is the history width of the structure
ARRAYS: dict[str, tuple[int | str, str, int]] = {
    # State (what a step changes; state.py)
    "kin": (N_KIN, "real", 1),
    "org": (2, "int", 1),
    "xref": (2, "real", 1),
    "first": (2, "real", 2),
    "nbc": (0, "int", 1),
    "nb": (0, "int", 1),
    "nbh": ("hist", "real", 1),
    "wlc": (0, "int", 1),
    "wl": (0, "int", 1),
    "wlh": ("hist", "real", 1),
    "flags": (0, "int", 1),
    "fvals": (0, "real", 1),
    "fcache": (2, "real", 1),
    # Model (static data; model.py)
    "prop": (N_PROP, "real", 1),
    "qmat": (N_QMAT, "real", 1),
    "tab": (0, "real", 1),
    "wall_geom": (4, "real", 1),
    "wall_info": (4, "int", 1),
    "prm": (0, "real", 1),
    "iprm": (0, "int", 1),
    "aux": (0, "real", 1),
    # Scratch (rebuilt from the state; state.py)
    "cells": (0, "int", 1),
    "pcell": (0, "int", 1),
    "tiles": (0, "int", 1),
    "sched": (0, "int", 1),
    "xr": (0, "real", 1),
    "xi": (0, "int", 1),
    "xv": (2, "real", 1),
}
NAMES = tuple(ARRAYS)

# A kernel hands its arrays to its body as one bundle object, built by a plain Python call at
# compile time; Taichi warns about such calls, which is expected here.
warnings.filterwarnings(
    "ignore", message=r".*Calling non-taichi function.*", category=SyntaxWarning
)


def array_type(name: str, real: Any, n_slots: int) -> Any:
    """The Taichi ndarray type of array ``name`` for float type real and history width."""
    width, kind, ndim = ARRAYS[name]
    dtype = real if kind == "real" else ti.i32
    if width == "hist":
        width = n_slots
    if width == 0:
        return ti.types.ndarray(dtype=dtype, ndim=ndim)
    return ti.types.ndarray(dtype=ti.types.vector(int(width), dtype), ndim=ndim)


_serial = itertools.count()


def make_kernel(
    name: str,
    body: Callable[..., Any],
    real: Any,
    n_slots: int,
    scalars: dict[str, Any] | None = None,
    arrays: tuple[str, ...] = NAMES,
    extra: dict[str, Any] | None = None,
    returns: Any = None,
    doc: str = "",
) -> Any:
    """A ``@ti.kernel`` ``name(*scalars, *arrays, *extra)`` that calls
    ``body(d, *scalars, *extra)`` with d the bundle of the arrays (and returns its value when
    returns, a Taichi scalar type, is given). scalars and extra map parameter names to their
    Taichi types (extra: arrays outside the declaration, such as a kernel's own outputs)."""
    scalars = scalars or {}
    extra = extra or {}
    types = {f"T_{k}": array_type(k, real, n_slots) for k in arrays}
    types.update({f"S_{k}": t for k, t in scalars.items()})
    types.update({f"E_{k}": t for k, t in extra.items()})
    params = [f"{k}: S_{k}" for k in scalars] + [f"{k}: T_{k}" for k in arrays]
    params += [f"{k}: E_{k}" for k in extra]
    bundle = ", ".join(f"{k}={k}" for k in arrays)
    call = ", ".join(["_pack(" + bundle + ")", *scalars, *extra])
    ret = " -> R_" if returns is not None else ""
    src = (
        f"def {name}({', '.join(params)}){ret}:\n"
        f"    {'return ' if returns is not None else ''}_body({call})\n"
    )
    fname = f"<taichi_dem kernel {name} {next(_serial)}>"
    linecache.cache[fname] = (len(src), None, src.splitlines(True), fname)
    ns: dict[str, Any] = {"_body": body, "_pack": lambda **a: Bundle(real, **a), **types}
    if returns is not None:
        ns["R_"] = returns
    exec(compile(src, fname, "exec", dont_inherit=True), ns)
    fn = ns[name]
    fn.__doc__ = doc
    return ti.kernel(fn)


def bundle_args(pool: dict[str, Any], arrays: tuple[str, ...] = NAMES) -> tuple:
    """The array arguments of a kernel made by :func:`make_kernel`, from a name -> array pool
    (the State's, the Model's and the Scratch arrays together)."""
    return tuple(pool[k] for k in arrays)


def graph_args(kernel: Any) -> list[Any]:
    """The symbolic arguments of a compute graph that dispatches kernel: one per parameter,
    named and typed as in its signature (ndarrays by dtype and ndim, scalars by type)."""
    out = []
    for a in inspect.signature(kernel).parameters.values():  # Taichi keeps the signature
        t = a.annotation
        if isinstance(t, ti.types.ndarray_type.NdarrayType):
            out.append(ti.graph.Arg(ti.graph.ArgKind.NDARRAY, a.name, dtype=t.dtype, ndim=t.ndim))
        else:
            out.append(ti.graph.Arg(ti.graph.ArgKind.SCALAR, a.name, t))
    return out
