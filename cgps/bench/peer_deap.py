"""The DEAP peer: a linear program as an expression tree, compiled and run by DEAP.

A Python user who wants GP would otherwise reach for DEAP, whose individuals
are expression trees turned into Python lambdas by ``deap.gp.compile``.  To
compare like with like, each linear program is translated into the tree
that computes the same output r0: a backward pass keeps its effective
instructions (a DAG), and expanding the DAG's shared subexpressions gives
the tree.  That expansion can grow exponentially (a register read twice is
copied twice), so sizes are computed first, on the DAG, and a tree past a
cap is reported rather than built.  The primitives wrap modulo 2^32 like the
machine; they take Python ints (one case per call, DEAP's usual way) or
numpy uint32 arrays (all cases in one call of the same lambda).

deap is optional (the ``bench`` extra); ``available()`` says if it imports.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..machine import isa
from ..machine.program import Program

try:
    from deap import gp as _gp
    import deap as _deap
except ImportError as _e:  # the optional `bench` extra is not installed
    _gp = _deap = None
    IMPORT_ERROR: ImportError | None = _e
else:
    IMPORT_ERROR = None

_M = isa.MASK32

#: DEAP refuses trees deeper than this ("Python cannot evaluate a tree higher
#: than 90", deap/gp.py, compile); deeper trees are reported, not compiled.
DEAP_MAX_DEPTH = 90


def available() -> bool:
    """True when deap imports."""
    return _gp is not None


def version() -> str | None:
    return getattr(_deap, "__version__", None) if _deap is not None else None


# The function set with the machine's semantics (docs/design.md, "The machine"):
# operands are unsigned 32-bit values; "& _M" wraps Python ints and is a
# no-op on numpy uint32, which wraps by itself.
def add(a, b):
    return (a + b) & _M


def sub(a, b):
    return (a - b) & _M


def mul(a, b):
    return (a * b) & _M


def shl(a, b):
    return (a << (b & 31)) & _M


def shr(a, b):
    return a >> (b & 31)


def xor(a, b):
    return a ^ b


def or_(a, b):
    return a | b


def and_(a, b):
    return a & b


#: The primitives by opcode (isa.OPS order).
PRIMITIVES = (add, sub, mul, shl, shr, xor, or_, and_)


@dataclass(frozen=True)
class TreeShape:
    """The size of the tree a program becomes, known before it is built."""

    effective: int
    """effective instructions (the DAG's operator nodes)"""
    dag_nodes: int
    """distinct nodes of the DAG, leaves included"""
    tree_nodes: int
    """nodes of the expanded tree (shared subexpressions copied)"""
    depth: int
    """depth of the tree (a leaf has depth 1)"""


def _dag(program: Program, n_inputs: int):
    """The DAG of r0's value: nodes are ("arg", i), ("const", v) or (op, a, b).

    Built forwards over the program (only what r0 finally depends on is
    reachable from the root).  Nodes are tuples shared by identity.
    """
    regs: list[tuple] = [("arg", i) if i < n_inputs else ("const", 0)
                         for i in range(isa.N_REGISTERS)]
    for w in program.words:
        ins = isa.decode(int(w))
        b = ("const", ins.x) if ins.imm else regs[ins.x]
        regs[ins.rd] = (ins.op, regs[ins.rs], b)
    return regs[0]


def _postorder(root):
    """Distinct DAG nodes, children before parents (iterative: no recursion limit)."""
    seen: set[int] = set()
    order = []
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        if done:
            order.append(node)
            continue
        if id(node) in seen:
            continue
        seen.add(id(node))
        stack.append((node, True))
        if isinstance(node[0], int):
            stack.append((node[2], False))
            stack.append((node[1], False))
    return order


def tree_shape(program: Program, n_inputs: int) -> TreeShape:
    """Sizes of ``program``'s tree, computed on the DAG (cheap however large the tree)."""
    order = _postorder(_dag(program, n_inputs))
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    ops = 0
    for node in order:
        if isinstance(node[0], int):
            ops += 1
            size[id(node)] = 1 + size[id(node[1])] + size[id(node[2])]
            depth[id(node)] = 1 + max(depth[id(node[1])], depth[id(node[2])])
        else:
            size[id(node)] = depth[id(node)] = 1
    root = order[-1]
    return TreeShape(effective=ops, dag_nodes=len(order), tree_nodes=size[id(root)],
                     depth=depth[id(root)])


class TreeTooLarge(ValueError):
    """The program's tree is past the cap (or DEAP's depth limit)."""


def primitive_set(n_inputs: int):
    """A DEAP PrimitiveSet of the eight operators over ``n_inputs`` arguments ARG0..."""
    if _gp is None:
        raise ImportError(f"deap is not installed (pip install 'cgps[bench]'): {IMPORT_ERROR}")
    pset = _gp.PrimitiveSet("cgps", n_inputs)
    for fn in PRIMITIVES:
        pset.addPrimitive(fn, 2)  # named after the function: add ... or_, and_
    return pset


def to_tree(program: Program, n_inputs: int, pset, max_nodes: int):
    """``program`` as a ``deap.gp.PrimitiveTree`` computing its r0.

    Raises TreeTooLarge past ``max_nodes`` nodes or DEAP's depth limit.
    """
    shape = tree_shape(program, n_inputs)
    if shape.tree_nodes > max_nodes:
        raise TreeTooLarge(f"{shape.tree_nodes} tree nodes > cap {max_nodes}")
    if shape.depth > DEAP_MAX_DEPTH:
        raise TreeTooLarge(f"depth {shape.depth} > DEAP's limit {DEAP_MAX_DEPTH}")
    prims = [pset.mapping[fn.__name__] for fn in PRIMITIVES]
    args = [pset.mapping[f"ARG{i}"] for i in range(n_inputs)]
    consts: dict[int, object] = {}

    def const(v: int):
        if v not in consts:
            consts[v] = _gp.Terminal(v, False, object)
        return consts[v]

    out = []
    stack = [_dag(program, n_inputs)]
    while stack:  # prefix order, iteratively
        node = stack.pop()
        kind = node[0]
        if isinstance(kind, int):
            out.append(prims[kind])
            stack.append(node[2])
            stack.append(node[1])
        elif kind == "arg":
            out.append(args[node[1]])
        else:
            out.append(const(node[1]))
    return _gp.PrimitiveTree(out)


def compile_tree(tree, pset):
    """DEAP's own compilation of a tree into a Python function of ARG0..."""
    return _gp.compile(tree, pset)


def run_cases(func, cases_u: list) -> list:
    """DEAP's usual evaluation: the compiled function called once per case.

    ``cases_u`` is a list of tuples of unsigned Python ints (prepared once,
    like a fitness-case table); returns r0 for each case, unsigned.
    """
    return [func(*row) for row in cases_u]


def run_vectorised(func, columns_u: list, n: int) -> np.ndarray:
    """The same compiled function called once with numpy uint32 columns (one per input)."""
    y = func(*columns_u)
    return np.broadcast_to(np.asarray(y, dtype=np.uint32), (n,))


def signed(values) -> np.ndarray:
    """Unsigned 32-bit results as int32, to compare with the backends."""
    return np.asarray(values, dtype=np.uint64).astype(np.uint32).view(np.int32)
