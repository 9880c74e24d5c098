"""The shared rollout loop, compiled with numba (docs/algorithm.md section 4).

:func:`integrate` computes what :func:`hmmr_bullet.core.rollout._integrate` computes, to
rounding (the tests ask 1e-9 relative); the numpy loop stays the reference, and runs a rule
without compiled twins and the two-HMM variant (:func:`supports`).

One step of the loop, for a block of starts (``step``, built by :func:`_make_step`), runs the
stages of :mod:`.stages` in the order of the algorithm: the log densities of the position, the
forward variable for rules that carry one, the rule's weights (``weights``: the rule's twin,
then the normalisation with the ``gmm`` fallback), the GMR mix of the per-state matrices, the
regression and the controller with its semi-implicit Euler step.

**Rules.** The loop calls each rule's compiled twin (``kernel_first``/``kernel_step``, beside
its numpy reference in :mod:`hmmr_bullet.core.activation`) through a dispatch on an integer
code. The shipped rules (:data:`~hmmr_bullet.core.activation.SHIPPED`) are compiled into the
loop, their codes the branches of a dispatch generated from that list. A rule registered later
is not: its twins are compiled on their own, for the arguments the loop passes
(:data:`TWIN_ARGS`), and its codes are their machine-code addresses, which the dispatch calls
(:func:`_call_at`). So registering a rule compiles two small functions, not the loop.

**Blocks.** Starts run in blocks of :data:`LANES`, one per SIMD lane (:mod:`.blocks`); the
same loop built for one lane (scalar code) runs a lone start and a batch's last few.

**Cache.** The two builds are cached on disk (``cache=True``: the Makefile compiles them at
install with :func:`main`). numba keys a cached function on its own
file's time stamp only, but this loop is compiled from several files (this one, :mod:`.stages`,
:mod:`.blocks` and :mod:`.activation`, the shipped rules' module). So each cached entry is a
closure over a *salt*, a hash of the content of all of them and of the rules' order
(:func:`source_salt`), and numba's index key includes a closure's values: an edit to any of
those files gives a new key, and the loop is compiled again. A registered rule's twins are
never cached on disk (even one decorated with ``cache=True``, :func:`_address`): they are
compiled in each process that runs them, from the source it has, so an edit to them (or to a
block they call) is always seen.
"""

from __future__ import annotations

import hashlib
import inspect
import itertools
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit, typeof, types
from numba.core import cgutils
from numba.extending import intrinsic

from ..errors import ModelError
from . import blocks, stages
from .activation import GMM, RULES, SHIPPED, ActivationRule, compiled_twins
from .blocks import JIT, RuleArrays
from .controller import Controller
from .gmr import GMR
from .stages import (Control, Model, Out, Rule, control_step, forward_variable, log_density, mix,
                     mix_saturated, new_scratch, normalise, regress, saturation, scratch_views, set_one_hot,
                     tick_sizes)

#: Starts per block. The vectorised loops pay a fixed cost per entry, so a block of one vector
#: (4 or 8) is too small; 32 keeps a block's working set in the L1 cache (docs/performance.md).
LANES = 32

#: From this many starts on, the rest of a batch runs as one block padded to LANES lanes;
#: fewer run one at a time (docs/performance.md).
PAD_FROM = 12


def _make_step(W: int, dispatch, tag: str):
    """One step of a block of ``W`` starts (see :func:`_make_loop`): the stages of
    :mod:`.stages` in the algorithm's order, the rule called through ``dispatch``."""

    def weights(t, rule, ln, R, rows, w, nb, n0, fallback):
        """The rule's GMR weights ``h`` at step ``t``, normalised (one count per step and start
        that fell back, whichever of the weights and the forward variable did). ``rows``: the
        block's arrays the rule reads and writes."""
        a, h, log_h, log_alpha, star_prev, star, m, s, bad, bad_alpha = rows
        dispatch(rule.first if t == 0 else rule.step, a, ln, h, log_h, log_alpha, star_prev, star, m, R, w)
        if rule.one_hot:  # nothing to normalise
            set_one_hot(star, h, log_h, w)
            for b in range(nb):
                if bad_alpha[b]:
                    fallback[n0 + b] += 1
        else:
            normalise(a, ln, R.log_w, h, log_h, m, s, w, bad)
            for b in range(nb):
                if bad[b] or (rule.forward and bad_alpha[b]):
                    fallback[n0 + b] += 1

    weights = _named(weights, f"weights_{tag}", _nrt=False)

    def step(t, rule, C, model, scratch, w, nb, n0, fallback, bound):
        """Step ``t`` of a block of ``w`` lanes (``nb`` of them starts ``n0..``) in ``scratch``:
        the weights, the regression and the controller, counting the fallbacks and the steps
        stopped on the bound."""
        (x1, xd, ln, a, h, log_h, alpha, log_alpha, M, v_hat, x_hat, d, xdd, c, m, s, star, star_prev, bad,
         bad_alpha, sat, c2, stopped) = scratch
        R = model.R
        log_density(x1, model.Q, ln, c, w)
        if rule.forward:
            forward_variable(t, ln, R, a, alpha, log_alpha, star_prev, m, s, bad_alpha, w)
        weights(t, rule, ln, R, (a, h, log_h, log_alpha, star_prev, star, m, s, bad, bad_alpha), w, nb, n0, fallback)
        if saturation(ln, h, model.log_norm, model.radius, sat, w):
            mix_saturated(h, sat, model.P, model.mu_v, M, rule.one_hot, star, c, c2, w)
        else:
            mix(h, model.P, M, rule.one_hot, star, c, w)
        regress(x1, xd, M, C.current, v_hat, x_hat, c, w)
        control_step(x1, xd, M, C, v_hat, x_hat, d, xdd, c, stopped, w)
        if C.bounded:
            for b in range(nb):
                if stopped[b]:
                    bound[n0 + b] += 1

    return _named(step, f"step{W}_{tag}", _nrt=False)


def _make_loop(W: int, dispatch, tag: str):
    """The loop for blocks of ``W`` starts (a compile-time constant: with ``W = 1`` the lane
    loops vanish and a lone start runs as scalar code; with ``W = LANES`` they vectorise),
    calling the rules through ``dispatch``; ``tag`` names the build (see :func:`_named`)."""
    step = _make_step(W, dispatch, tag)

    def steps(rule, x0, C, model, out, w, scratch):
        """The loop of ``run``, in the block's arrays ``scratch`` (:func:`new_scratch`)."""
        N, T, D = out.X.shape
        K = model.R.log_w.shape[0]
        record_h = out.H.shape[1] == T
        x1, xd, h = scratch.x1, scratch.xd, scratch.h
        for n0 in range(0, N, w):
            nb = min(w, N - n0)  # starts in this block; the other lanes compute and are not written
            for r in range(D):
                for b in range(w):
                    x1[r, b] = x0[n0 + (b if b < nb else 0), r]
                    xd[r, b] = 0.0
            for b in range(w):
                x1[D, b] = 1.0  # homogeneous: x1 = [x - origin, 1]
            for t in range(T):
                for b in range(nb):
                    for r in range(D):
                        out.X[n0 + b, t, r] = x1[r, b]
                        out.Xd[n0 + b, t, r] = xd[r, b]
                step(t, rule, C, model, scratch, w, nb, n0, out.fallback, out.stopped)
                if record_h:  # the weights the step used (the controller does not touch them)
                    for b in range(nb):
                        for k in range(K):
                            out.H[n0 + b, t, k] = h[k, b]

    steps = _named(steps, f"steps{W}_{tag}", _nrt=False)

    def run(rule, x0, C, model, out, lanes):
        """Integrate every start of ``x0`` (N, D), shifted, from rest into ``out``, ``W`` starts
        at a time (the last block padded with copies of its first start).

        ``lanes`` is ``W`` again, as a run-time value: LLVM vectorises a loop of unknown trip
        count with run-time overlap checks, and one of a known 32 as poorly unrolled code."""
        w = 1 if W == 1 else lanes  # W = 1: every lane loop folds away
        D = out.X.shape[2]
        steps(rule, x0, C, model, out, w, new_scratch(D, model.R.log_w.shape[0], model.P.shape[1], w))

    if W == 1:  # a policy's tick (core/policy.py): one start, one step, its state kept in scratch
        def tick(rule, C, model, scratch, t, x, fallback, bound):
            """Step ``t`` from the measured (shifted) position ``x`` (D,), with the velocity and
            the rule's memory ``scratch`` holds from the previous tick (at rest for ``t = 0``);
            ``fallback``, ``bound`` (1,): the steps that fell back or were stopped, so far."""
            D = x.shape[0]
            x1, xd = scratch.x1, scratch.xd
            for r in range(D):
                x1[r, 0] = x[r]
                if t == 0:
                    xd[r, 0] = 0.0
            x1[D, 0] = 1.0
            step(t, rule, C, model, scratch, 1, 1, 0, fallback, bound)

        return _named(run, f"loop{W}_{tag}"), _named(tick, f"tick_{tag}", _nrt=False)

    return _named(run, f"loop{W}_{tag}"), None


def _named(fn, name: str, **options):
    """``fn`` compiled under its own name. Machine code loaded from the cache keeps the names
    its symbols had in the process that compiled it; two builds of the loop in one process
    (with two salts) would otherwise define the same symbol twice, and calls would bind to the
    first. Each build's own functions carry the build's tag."""
    fn.__name__ = fn.__qualname__ = name
    return njit(**{**JIT, **options})(fn)


#: The numba types the loop calls a rule's twin with, in the order of the twins' signature:
#: ``a, ln, h, log_h, log_alpha`` (K, lanes), ``star_prev, star`` (lanes,) int, ``m`` (lanes,),
#: ``R`` and ``w`` (the lanes in use). A registered rule's twins are compiled for these.
TWIN_ARGS = (*(types.float64[:, ::1],) * 5, *(types.int64[::1],) * 2, types.float64[::1],
             typeof(RuleArrays(*(np.zeros(1),) * 2, *(np.zeros((1, 1)),) * 4, 0.0)), types.intp)


@intrinsic
def _call_at(typingctx, address, a, ln, h, log_h, log_alpha, star_prev, star, m, R, w):
    """Call the twin compiled for :data:`TWIN_ARGS` whose machine code starts at ``address``
    (:func:`_address`), the way numba calls a compiled function; an error it returns is the
    caller's."""
    sig = types.void(types.intp, *TWIN_ARGS)

    def codegen(context, builder, sig, args):
        fnty = context.call_conv.get_function_type(types.void, sig.args[1:])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        status, _ = context.call_conv.call_function(builder, fn, types.void, sig.args[1:], args[1:])
        with cgutils.if_unlikely(builder, status.is_error):
            context.call_conv.return_status_propagate(builder, status)
        return context.get_dummy_value()

    return sig, codegen


def _address(rule: type[ActivationRule], twin) -> tuple[object, int]:
    """``twin`` of the registered ``rule`` compiled for :data:`TWIN_ARGS`, and the address of its
    machine code (the dispatcher is kept with it: it owns that code).

    The twin is always compiled again from its Python function, with its own options but
    without a disk cache or a signature of its own: a cache follows only the twin's file (an
    edit to a block it calls would not be seen), and a dispatcher compiled for other
    signatures refuses new ones. It must return nothing: the loop keeps no room for a value.
    """
    name = f"rule {rule.name!r}: its compiled twin {getattr(twin, '__name__', twin)!r}"
    try:
        # blocks.compiled's options, then a dispatcher's own (but nopython: njit sets it, and warns)
        own = {k: v for k, v in getattr(twin, "targetoptions", {}).items() if k != "nopython"}
        fn = njit(**{**JIT, "_nrt": False, **own})(getattr(twin, "py_func", twin))
        fn.compile(TWIN_ARGS)
    except Exception as err:  # numba's typing and lowering errors have no common base
        raise ModelError(f"{name} does not compile for the loop's arguments: {_compile_error(err)}") from err
    cres = fn.overloads[TWIN_ARGS]
    if cres.signature.return_type != types.none:
        raise ModelError(f"{name} returns {cres.signature.return_type}; a twin writes its weights into its "
                         "arguments and returns nothing")
    return fn, cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)


def _compile_error(err: Exception) -> str:
    """numba's compile error in one line: its reason (the line after its pipeline's name) and
    where in the twin's source (the last unindented ``File ...`` line)."""
    lines = str(err).splitlines()
    reason = next((ln.strip() for ln in lines if ln.strip() and not ln.startswith("Failed in ")), type(err).__name__)
    where = next((ln.rstrip(":") for ln in reversed(lines) if ln.startswith('File "')), None)
    return f"{reason} ({where})" if where else reason


def _make_dispatch(twins: list, tag: str):
    """``dispatch(code, *args)``: calls ``twins[code](*args)``, or, for a code past the list,
    the twin whose machine code starts there (:func:`_call_at`). numba calls a function known
    at compile time, so the chain of branches is generated from the list."""
    args = "a, ln, h, log_h, log_alpha, star_prev, star, m, R, w"
    lines = [f"def dispatch(code, {args}):", f"    if code >= {len(twins)}:", f"        call_at(code, {args})"]
    for i in range(len(twins)):
        lines += [f"    elif code == {i}:", f"        twin{i}({args})"]
    namespace = {f"twin{i}": f for i, f in enumerate(twins)} | {"call_at": _call_at}
    exec("\n".join(lines), namespace)  # noqa: S102 -- source generated above from the registry
    return _named(namespace["dispatch"], f"dispatch_{tag}", _nrt=False)


def source_salt(files: list[str], extra: str = "") -> int | None:
    """A 63-bit hash of the content of ``files`` and of ``extra``; None if a file cannot be
    read (then nothing may be cached)."""
    digest = hashlib.sha256(extra.encode())
    for f in files:
        try:
            digest.update(Path(f).read_bytes())
        except (OSError, TypeError):
            return None
    return int.from_bytes(digest.digest()[:8], "little") >> 1


# The cached entry points, named for their build (:func:`_named`; so each build has an index
# file of its own). ``salt`` is a closure value, so it is part of numba's cache key. The loops
# they call are module globals, not closure values: a closure value that holds a dispatcher
# pickles to a new key in every process, so nothing would ever be loaded from the cache.
_BLOCK_LOOP = _ONE_LOOP = _TICK = None


def _block_entry(salt: int, tag: str, cache: bool):
    def run_block(rule, x0, C, model, out, lanes):
        _BLOCK_LOOP(rule, x0, C, model, out, lanes)
        return salt

    return _named(run_block, f"run_block_{tag}", cache=cache)


def _tick_entry(salt: int, tag: str, cache: bool):
    def run_tick(rule, C, model, floats, ints, bools, t, x, counts):
        scratch = scratch_views(floats, ints, bools, x.shape[0], model.log_norm.shape[0], model.P.shape[1])
        _TICK(rule, C, model, scratch, t, x, counts[0:1], counts[1:2])
        return salt

    # no reference counting: the scratch is views of the caller's buffers, which outlive the call
    return _named(run_tick, f"run_tick_{tag}", cache=cache, _nrt=False)


def _one_entry(salt: int, tag: str, cache: bool):
    def run_one(rule, x0, C, model, out, lanes):
        _ONE_LOOP(rule, x0, C, model, out, lanes)
        return salt

    return _named(run_one, f"run_one_{tag}", cache=cache)


class _Build(NamedTuple):
    """The loop, and the codes of the rules it runs: a shipped rule's (``codes``) are its twins'
    indices in the dispatch (``twins``); a registered rule's (in ``registered``, added when it
    first runs, :func:`_codes`) are their addresses, kept with the dispatchers that own that
    machine code."""

    codes: dict
    twins: tuple
    registered: dict
    run_block: object
    run_one: object
    run_tick: object
    salt: int | None


_build: _Build | None = None
_uncached = itertools.count()


def build() -> _Build:
    """The loop, built for the shipped rules when it is first asked for."""
    global _build, _BLOCK_LOOP, _ONE_LOOP, _TICK
    if _build is not None:
        return _build
    rules = tuple(r for r in SHIPPED if compiled_twins(r))
    twins: list = []  # each distinct twin once: rules share the HMM's first step
    code = lambda f: twins.index(f) if f in twins else twins.append(f) or len(twins) - 1  # noqa: E731
    codes = {r: (code(r.kernel_first), code(r.kernel_step)) for r in rules}
    files = [__file__, stages.__file__, blocks.__file__] + [_source_file(r) for r in rules]
    salt = source_salt(files, extra=repr([(r.__module__, r.__qualname__) for r in rules]))
    cache = salt is not None
    # a build that cannot be cached is named by a counter: its names need only be new here
    tag = f"{salt:016x}" if cache else f"local{next(_uncached)}"
    salt = 0 if salt is None else salt
    dispatch = _make_dispatch(twins, tag)
    # read by the entries when they are compiled (a cache hit does not need them)
    (_BLOCK_LOOP, _), (_ONE_LOOP, _TICK) = _make_loop(LANES, dispatch, tag), _make_loop(1, dispatch, tag)
    _build = _Build(codes, tuple(twins), {}, _block_entry(salt, tag, cache), _one_entry(salt, tag, cache),
                    _tick_entry(salt, tag, cache), salt if cache else None)
    return _build


def _codes(b: _Build, rule: type[ActivationRule]) -> tuple[int, int]:
    """The codes of ``rule``'s two twins: a shipped twin (a registered rule may inherit one) by
    its index, another by the address of its machine code, compiled the first time it runs."""
    if rule in b.codes:
        return b.codes[rule]
    if rule not in b.registered:
        codes, owners = [], []
        for twin in (rule.kernel_first, rule.kernel_step):
            if twin in b.twins:
                codes.append(b.twins.index(twin))
            else:
                fn, address = _address(rule, twin)
                codes.append(address)
                owners.append(fn)
        # one entry, codes with the code's owners; the first of two threads that compiled it wins
        b.registered.setdefault(rule, (tuple(codes), tuple(owners)))
    return b.registered[rule][0]


def _source_file(rule: type) -> str | None:
    try:
        return inspect.getsourcefile(rule)
    except TypeError:  # defined in an interactive session
        return None


def supports(rule, acc=None) -> bool:
    """True if the compiled loop runs ``rule`` (a registered rule with compiled twins of its
    own methods) without an acceleration model; otherwise the rollout runs the numpy loop. A
    registered rule's twins are compiled when it first runs: one that does not compile for the
    loop, or returns a value, is a :class:`~hmmr_bullet.errors.ModelError` then."""
    return acc is None and type(rule) in RULES.values() and compiled_twins(type(rule))


def integrate(x, n_steps: int, ctl: Controller, *, record_h: bool = True, threads: int = 1):
    """The compiled twin of :func:`hmmr_bullet.core.rollout._integrate` (no acceleration model).

    Parameters
    ----------
    x : ndarray, shape (N, D)
        Start points, shifted by ``ctl.gmr.origin``.
    n_steps : int
    ctl : Controller
        Its rule an instance of a rule the loop runs (:func:`supports`); a step that would
        leave its box is stopped on it.
    record_h : bool
    threads : int
        Run chunks of starts on this many threads (the loop releases the GIL).

    Returns
    -------
    X, Xd : ndarray, shape (N, n_steps, D)
        Positions (shifted) and velocities.
    H : ndarray, shape (N, n_steps, K), or None
    fallback, stopped : ndarray of int, shape (N,)
        Steps that fell back to the gmm weights, and steps stopped on the box.
    """
    b = build()
    x = np.ascontiguousarray(x, dtype=float)
    N, D = x.shape
    K = len(ctl.rule.log_weights)
    out = Out(np.empty((N, n_steps, D)), np.empty((N, n_steps, D)),
              np.empty((N, n_steps, K)) if record_h else np.empty((N, 0, K)), np.zeros(N, dtype=np.int64),
              np.zeros(N, dtype=np.int64))
    spec, C, model = _arguments(b, ctl)

    def run(entry, lo, hi):
        part = Out(out.X[lo:hi], out.Xd[lo:hi], out.H[lo:hi], out.fallback[lo:hi], out.stopped[lo:hi])
        entry(spec, x[lo:hi], C, model, part, LANES)

    def chunk(lo, hi):
        # whole blocks, then the rest one start at a time, or as one padded block if that is cheaper
        full = hi if (hi - lo) % LANES >= PAD_FROM else lo + (hi - lo) // LANES * LANES
        if full > lo:
            run(b.run_block, lo, full)
        if hi > full:
            run(b.run_one, full, hi)

    threads = max(1, min(int(threads), N // 64))  # a thread for fewer starts costs more than it saves
    if threads == 1:
        chunk(0, N)
    else:
        # whole blocks per thread; a start's numbers do not depend on where it runs
        bounds = np.minimum(np.round(np.linspace(0, N, threads + 1) / LANES).astype(int) * LANES, N)
        bounds[-1] = N
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(chunk, bounds[:-1], bounds[1:]))
    return out.X, out.Xd, (out.H if record_h else None), out.fallback, out.stopped


def _arguments(b: _Build, ctl: Controller) -> tuple[Rule, Control, Model]:
    """The loop's arguments for a rollout's controller (:func:`integrate`, :class:`Tick`)."""
    gmr, rule, KP, box = ctl.gmr, ctl.rule, ctl.KP, ctl.box
    D = len(gmr.origin)
    first, step = _codes(b, type(rule))
    spec = Rule(first, step, bool(rule.forward_belief), bool(rule.one_hot))
    box_lo, box_hi = (np.zeros(D), np.zeros(D)) if box is None else box
    C = Control(float(ctl.tau), KP is None, bool(ctl.current),
                np.ascontiguousarray(np.zeros((D, D)) if KP is None else KP, dtype=float), box is not None,
                np.ascontiguousarray(box_lo, dtype=float), np.ascontiguousarray(box_hi, dtype=float))
    model = Model(gmr.Q_upper, gmr.per_state, rule.kernel_arrays(), np.ascontiguousarray(gmr.log_norm, dtype=float),
                  np.ascontiguousarray(gmr.mu_v, dtype=float), float(ctl.radius))
    return spec, C, model


def _entry_point(dispatcher, args: tuple):
    """The machine code ``dispatcher`` runs for ``args``, callable with arguments of the same
    types: the dispatcher itself first works out the numba type of every argument at each call,
    which for the tick's named tuples of arrays costs several times the step. None if this
    numba does not expose it (then the dispatcher itself is called)."""
    try:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
        return dispatcher.overloads[sig].entry_point
    except (AttributeError, KeyError, TypeError):
        return None


class Tick:
    """One start's controller, one step per call, in the compiled loop: what
    :class:`~hmmr_bullet.core.policy.Policy` runs for a rule with compiled twins. The velocity
    and the rule's memory (weights, forward variable) stay in the loop's own scratch arrays
    between calls.

    Parameters
    ----------
    ctl : Controller
        As for :func:`integrate` (positions shifted by ``ctl.gmr.origin``).
    """

    def __init__(self, ctl: Controller):
        self._ctl = ctl
        self._bind()
        D, K = len(ctl.gmr.origin), len(ctl.rule.log_weights)
        nf, ni, nb = tick_sizes(D, K, self._model.P.shape[1])
        self._buffers = (np.zeros(nf), np.zeros(ni, dtype=np.int64), np.zeros(nb, dtype=np.bool_))
        self._counts = np.zeros(2, dtype=np.int64)
        self.t = 0
        self._views()

    def _bind(self) -> None:
        """The loop's arguments and build of this process (a registered twin's code is the
        address of its machine code here)."""
        self._build = build()
        self._spec, self._C, self._model = _arguments(self._build, self._ctl)
        self._run = None  # the compiled tick's own entry, once the first call has found it

    def _views(self) -> None:
        """The scratch and the two counters as views into the buffers."""
        D, K, L = len(self._ctl.gmr.origin), len(self._ctl.rule.log_weights), self._model.P.shape[1]
        self.scratch = scratch_views.py_func(*self._buffers, D, K, L)  # the same memory, read here
        self.fallback, self.bound = self._counts[0:1], self._counts[1:2]

    def __getstate__(self) -> dict:
        # what the tick remembers travels (a policy sent to another process); the views, the
        # machine code and the registered twins' addresses are of this process and are found
        # again where it is unpickled
        return {"ctl": self._ctl, "tau": self._C.tau, "buffers": self._buffers, "counts": self._counts, "t": self.t}

    def __setstate__(self, state: dict) -> None:
        self._ctl = state["ctl"]
        self._bind()
        self._C = self._C._replace(tau=state["tau"])
        self._buffers, self._counts, self.t = state["buffers"], state["counts"], state["t"]
        self._views()

    def __call__(self, x: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """Step from the shifted position ``x`` (D,) over ``tau`` s: the next shifted position
        and the velocity, views into the scratch (copy them to keep them)."""
        if tau != self._C.tau:
            self._C = self._C._replace(tau=float(tau))
        args = (self._spec, self._C, self._model, *self._buffers, self.t, np.ascontiguousarray(x, dtype=float),
                self._counts)
        if self._run is not None:
            self._run(*args)
        else:  # the first call: compiled or loaded by the dispatcher, which then hands its entry over
            self._build.run_tick(*args)
            self._run = _entry_point(self._build.run_tick, args) or self._build.run_tick
        self.t += 1
        D = len(x)
        return self.scratch.x1[:D, 0], self.scratch.xd[:, 0]

    @property
    def h(self) -> np.ndarray:
        """The weights of the last step (K,), a view."""
        return self.scratch.h[:, 0]


def warm() -> float:
    """Compile (or load from the cache) both builds of the loop and the tick, and the distances of
    :mod:`hmmr_bullet.core.distance_kernel`; returns the seconds taken."""
    from . import distance_kernel  # its own compiled functions: loaded here to be warmed, not by every import

    t0 = time.perf_counter()
    rng = np.random.default_rng(0)
    K, D = 3, 2
    means = rng.normal(size=(K, 2 * D))
    covars = np.tile(np.eye(2 * D), (K, 1, 1))
    gmr = GMR.from_params(means, covars)
    transmat = np.full((K, K), 1.0 / K)
    rule = GMM(np.log(np.full(K, 1.0 / K)), np.full(K, 1.0 / K), transmat)
    # a block and one start: both builds of the loop (one compiled signature serves every rule)
    ctl = Controller(gmr, rule, 0.01, None, False, (np.full(D, -1.0), np.full(D, 1.0)))
    integrate(rng.normal(size=(LANES + 1, D)), 3, ctl)
    Tick(ctl)(np.zeros(D), 0.01)  # and a policy's tick
    distance_kernel.warm()
    return time.perf_counter() - t0


def main() -> None:
    """Fill the cache after an install (the Makefile's install step)."""
    print(f"hmmr_bullet: compiled rollout ready ({warm():.1f} s)", file=sys.stderr)
