# Copyright 2026 primary_controller maintainers
# SPDX-License-Identifier: Apache-2.0
"""
The tracing compiler of the fast kernels: an algorithm traced once per model becomes a program.

A kernel is the arithmetic of an algorithm traced once per model on placeholder scalars
(`Symbol`): model constants are folded in (x * 0, x * 1, x + 0, x - x vanish, constant factors
merge), repeated sub-expressions are shared and unused ones dropped (`Tape`), and what remains
is emitted as a straight-line numpy program over rows of samples (one ufunc call per remaining
operation, results in reused buffers) and as the same program on Python floats for one sample
(`compile_kernel` -> `Kernel`). The operations are the ones of the traced algorithm, so the
result is exact to rounding (the folding assumes finite inputs: 0 * x is 0). The cost is the
number of remaining operations: each ufunc call has a fixed overhead (~0.3 us) and then streams
its samples (~0.2-0.4 ns each). Written by hand (numpy has no expression compiler; numexpr or a C
code generator would add a build or a dependency): ~350 lines, no dependency beyond numpy.
"""
from dataclasses import dataclass

import numpy as np


class Symbol:
    """A traced scalar: one row of samples in the kernel. Arithmetic records on the tape."""

    __slots__ = ('tape', 'i')
    __array_ufunc__ = None        # numpy scalars defer to the reflected operators below

    def __init__(self, tape, i):
        self.tape = tape
        self.i = i

    def __add__(self, other):
        return self.tape.add(self, other)

    __radd__ = __add__

    def __sub__(self, other):
        return self.tape.sub(self, other)

    def __rsub__(self, other):
        return self.tape.sub(other, self)

    def __mul__(self, other):
        return self.tape.mul(self, other)

    __rmul__ = __mul__

    def __neg__(self):
        return self.tape.neg(self)


def _as_value(x):
    return x if isinstance(x, Symbol) else float(x)


class Tape:
    """Records operations on `Symbol` with constant folding and common sub-expression sharing."""

    def __init__(self):
        self.ops = []          # (kind, a, b): a, b are Symbol, float or None
        self.memo = {}

    def _key(self, x):
        return x.i if isinstance(x, Symbol) else ('c', x)

    def _emit(self, kind, a=None, b=None):
        key = (kind, self._key(a), self._key(b))
        hit = self.memo.get(key)
        if hit is None:
            hit = Symbol(self, len(self.ops))
            self.ops.append((kind, a, b))
            self.memo[key] = hit
        return hit

    def input(self, k):
        """Return the placeholder of input row k."""
        return self._emit('in', float(k))

    def tan(self, x):
        return self._emit('tan', x) if isinstance(x, Symbol) else float(np.tan(x))

    def reciprocal(self, x):
        return self._emit('recip', x) if isinstance(x, Symbol) else 1.0 / x

    def cos_sin(self, x):
        """
        Return cos x, sin x from t = tan(x / 2): (1 - t^2) / (1 + t^2), 2 t / (1 + t^2).

        numpy's tan is vectorised (SIMD) where sin and cos are not: this is ~2x cheaper than
        both, within 2.2e-16 of np.cos, np.sin (absolute) for any x (t -> inf at x = +-pi
        still gives -1 and sin to rounding).
        """
        if not isinstance(x, Symbol):
            return float(np.cos(x)), float(np.sin(x))
        t = self.tan(self.mul(x, 0.5))
        t2 = self.mul(t, t)
        r = self.reciprocal(self.add(t2, 1.0))
        return self.mul(self.sub(1.0, t2), r), self.mul(self.mul(t, r), 2.0)

    def _neg_of(self, x):
        if isinstance(x, Symbol):
            kind, a, _ = self.ops[x.i]
            if kind == 'neg':
                return a
        return None

    def neg(self, a):
        a = _as_value(a)
        if not isinstance(a, Symbol):
            return -a
        inner = self._neg_of(a)
        return inner if inner is not None else self._emit('neg', a)

    def _scaled(self, x):
        """Return (base, factor) with x = base * factor (factor 1.0 unless x = base * const)."""
        kind, base, c = self.ops[x.i]
        if kind == 'mul' and not isinstance(c, Symbol):
            return base, c
        if kind == 'neg':
            return base, -1.0
        return x, 1.0

    def add(self, a, b):
        a, b = _as_value(a), _as_value(b)
        if not isinstance(a, Symbol):
            if not isinstance(b, Symbol):
                return a + b
            a, b = b, a
        if not isinstance(b, Symbol):
            return a if b == 0.0 else self._emit('add', a, b)
        return self._combine(a, b, 1.0)

    def sub(self, a, b):
        a, b = _as_value(a), _as_value(b)
        if not isinstance(b, Symbol):
            if not isinstance(a, Symbol):
                return a - b
            return a if b == 0.0 else self._emit('sub', a, b)
        if not isinstance(a, Symbol):
            return self.neg(b) if a == 0.0 else self._emit('sub', a, b)
        return self._combine(a, b, -1.0)

    def _combine(self, a, b, sign):
        """Return a + sign b for two Symbol (sign +-1)."""
        (x, ca), (y, cb) = self._scaled(a), self._scaled(b)
        if x.i == y.i:
            return self.mul(x, ca + sign * cb)    # x ca + x cb = x (ca + cb); x - x = 0
        nb = self._neg_of(b)
        if nb is not None:
            return self._combine(a, nb, -sign)
        if sign < 0.0:
            return self._emit('sub', a, b)
        na = self._neg_of(a)
        if na is not None:
            return self._emit('sub', b, na)
        if b.i < a.i:
            a, b = b, a
        return self._emit('add', a, b)

    def mul(self, a, b):
        a, b = _as_value(a), _as_value(b)
        if not isinstance(a, Symbol):
            if not isinstance(b, Symbol):
                return a * b
            a, b = b, a
        if not isinstance(b, Symbol):
            if b == 0.0:
                return 0.0
            if b == 1.0:
                return a
            if b == -1.0:
                return self.neg(a)
            na = self._neg_of(a)
            if na is not None:
                return self.mul(na, -b)
            kind, x, c = self.ops[a.i]
            if kind == 'mul' and not isinstance(c, Symbol):
                return self.mul(x, c * b)       # (x c) b = x (c b), to rounding
            return self._emit('mul', a, b)
        na, nb = self._neg_of(a), self._neg_of(b)
        if na is not None and nb is not None:
            a, b = na, nb
        elif na is not None:
            return self.neg(self.mul(na, b))
        elif nb is not None:
            return self.neg(self.mul(a, nb))
        if b.i < a.i:
            a, b = b, a
        return self._emit('mul', a, b)


_UFUNCS = {'add': np.add, 'sub': np.subtract, 'mul': np.multiply, 'neg': np.negative,
           'tan': np.tan, 'recip': np.reciprocal}


@dataclass
class Kernel:
    """
    A compiled straight-line program: rows of inputs (n_in, N) -> rows of outputs (n_out, N).

    `fn(inp, out, work)` is the program on numpy rows, `one(inputs)` the same program on Python
    floats (a sequence of n_in -> a tuple of n_out), `source` its text. `ops` is the number of
    ufunc calls per chunk of samples (the cost: each call has a fixed overhead, ~0.3 us, and then
    streams its chunk, ~0.2 ns per sample). Samples are processed in equal chunks of at most
    `chunk` columns (bounding the work buffers); up to `scalar_below` samples run on floats.
    """

    fn: object
    n_in: int
    n_out: int
    n_work: int
    ops: int
    source: str
    one: object = None
    chunk: int = 16384
    scalar_below: int = 8

    def __call__(self, inp, out=None):
        """
        Return the outputs (n_out, N) of the inputs (n_in, N) (C-contiguous float rows).

        out: optional sequence of n_out writable rows (N,) (any strides) to fill instead.
        """
        N = inp.shape[1]
        if out is None:
            out = np.empty((self.n_out, N))
        if N <= self.scalar_below:
            # A few samples: the same program on floats (bitwise equal, no per-call overhead).
            for k, column in enumerate(inp.T.tolist()):
                values = self.one(column)
                if isinstance(out, np.ndarray):
                    out[:, k] = values
                else:
                    for row, v in zip(out, values):
                        row[k] = v
            return out
        # Equal chunks; work rows padded by 64 bytes (rows a power of two apart alias in cache).
        size = -(-N // -(-N // self.chunk))
        work = _aligned_rows(self.n_work, size)
        if size == N:
            self.fn(inp, out, work)
            return out
        for s in range(0, N, size):
            e = min(N, s + size)
            rows = out[:, s:e] if isinstance(out, np.ndarray) else [r[s:e] for r in out]
            self.fn(inp[:, s:e], rows, work if e - s == size else work[:, :e - s])
        return out


def _aligned_rows(count, size):
    """
    Return count rows of size floats, each on a 64-byte boundary and 64 bytes apart at least.

    An unaligned buffer costs the kernels up to ~25 %.
    """
    stride = -(-size // 8) * 8 + 8
    raw = np.empty(count * stride + 8)
    offset = (-raw.ctypes.data % 64) // 8
    return raw[offset:offset + count * stride].reshape(count, stride)[:, :size]


def _live(ops, outputs):
    """Return, per tape entry, whether an output depends on it."""
    live = [False] * len(ops)
    stack = [o.i for o in outputs if isinstance(o, Symbol)]
    while stack:
        i = stack.pop()
        if live[i]:
            continue
        live[i] = True
        kind, a, b = ops[i]
        if kind != 'in':
            stack += [x.i for x in (a, b) if isinstance(x, Symbol)]
    return live


_SCALAR = {'add': '{} + {}', 'sub': '{} - {}', 'mul': '{} * {}', 'neg': '-{}',
           'tan': '_tan({})', 'recip': '1.0 / {}'}


def _compile_scalar(ops, live, n_in, outputs, name):
    """Return the same program on Python floats: a sequence of n_in floats -> tuple."""
    consts = {}

    def ref(x):
        if isinstance(x, Symbol):
            return f'x{x.i}'
        if np.isfinite(x):
            return repr(x)
        key = consts.setdefault(x, f'_k{len(consts)}')
        return key

    body = [f'def {name}(inp):']
    if n_in:
        body.append('    ' + ''.join(f'x{i}, ' for i, (kind, _, _) in enumerate(ops)
                                     if kind == 'in') + '= inp')
    for i, (kind, a, b) in enumerate(ops):
        if live[i] and kind != 'in':
            body.append(f'    x{i} = ' + _SCALAR[kind].format(
                *[ref(x) for x in (a, b) if x is not None]))
    body.append('    return (' + ''.join(f'{ref(o)}, ' for o in outputs) + ')')
    scope = {'_tan': lambda x: float(np.tan(x))}
    scope.update({key: x for x, key in consts.items()})
    exec(compile('\n'.join(body) + '\n', f'<{name}>', 'exec'), scope)
    return scope[name]


def compile_kernel(tape, n_in, outputs, name='kernel'):
    """Return the `Kernel` computing `outputs` (Symbol or constants) from the tape's inputs."""
    ops = tape.ops
    outputs = [_as_value(o) for o in outputs]
    live = _live(ops, outputs)
    last = {}
    for i, (kind, a, b) in enumerate(ops):
        if live[i] and kind != 'in':
            for x in (a, b):
                if isinstance(x, Symbol):
                    last[x.i] = i
    dest = {}
    for k, o in enumerate(outputs):
        if isinstance(o, Symbol) and ops[o.i][0] != 'in' and o.i not in dest:
            dest[o.i] = f'o{k}'
    consts = {}
    names = {}

    def ref(x):
        # Constants are 0-d arrays: a ufunc converts a Python float on every call.
        if isinstance(x, Symbol):
            return names[x.i]
        key = consts.get(x)
        if key is None:
            key = consts[x] = f'_k{len(consts)}'
        return key

    free, n_work, body, count = [], 0, [], 0
    for i, (kind, a, b) in enumerate(ops):
        if not live[i]:
            continue
        if kind == 'in':
            names[i] = f'i{int(a)}'
            continue
        args = [ref(x) for x in (a, b) if x is not None]
        for x in (a, b):
            if isinstance(x, Symbol) and last.get(x.i) == i and ops[x.i][0] != 'in' \
                    and x.i not in dest and names[x.i] not in free:
                free.append(names[x.i])
        if i in dest:
            target = dest[i]
        elif free:
            target = free.pop()
        else:
            target = f'w{n_work}'
            n_work += 1
        names[i] = target
        body.append(f'    _{kind}({", ".join(args)}, {target})')
        count += 1
    for k, o in enumerate(outputs):
        if not isinstance(o, Symbol):
            body.append(f'    o{k}.fill({ref(o)})')
        elif dest.get(o.i) != f'o{k}':
            body.append(f'    _copy(o{k}, {names[o.i]})')
            count += 1
    head = [f'def {name}(inp, out, work):']
    if n_in:
        head.append('    ' + ''.join(f'i{k}, ' for k in range(n_in)) + '= inp')
    head.append('    ' + ''.join(f'o{k}, ' for k in range(len(outputs))) + '= out')
    if n_work:
        head.append('    ' + ''.join(f'w{k}, ' for k in range(n_work)) + '= work')
    source = '\n'.join(head + body) + '\n'
    scope = {f'_{k}': f for k, f in _UFUNCS.items()}
    scope['_copy'] = np.copyto
    scope.update({key: np.array(x) for x, key in consts.items()})
    exec(compile(source, f'<{name}>', 'exec'), scope)
    kernel = Kernel(scope[name], n_in, len(outputs), n_work, count, source,
                    _compile_scalar(ops, live, n_in, outputs, name + '_one'))
    return kernel


def trace_inputs(n_rows):
    """Return a new tape and the placeholders of its n_rows input rows."""
    tape = Tape()
    return tape, [tape.input(k) for k in range(n_rows)]


def trig_of(tape, q):
    """Return trig(i) -> (cos q_i, sin q_i) on the tape, each traced once."""
    memo = {}

    def trig(i):
        if i not in memo:
            memo[i] = tape.cos_sin(q[i])
        return memo[i]
    return trig
