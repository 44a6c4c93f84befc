"""Batch fitting (the AIMGP use beside the robot): evolve a program mapping integer inputs to a target.

``fit(X, y)`` runs the paper's steady-state tournament of four (two matches,
crossover and mutation at Table 1's rates) with every individual evaluated
on all the cases at once through the fastest backend; an individual is
compiled once, when born, and since the cases do not change its error is
measured once and remembered.  The search stops at the budget or as soon as
an exact program (error 0) is found.

Beside the paper's single population the search can run several
populations side by side (``n_populations``, taking turns, the best of each
migrating to the next now and then) and restart a population that has not
improved for a while (``restart_after``): cheap insurance against a
population of 36 converging on a wrong program.  Everything random comes
from one ``np.random.Generator`` seeded by ``seed``, and a run can be
checkpointed and resumed bit for bit.

``cgps.fit`` is the function (the package exports it under the module's
name); reach the rest with ``from cgps.gp.fit import Fitter, ERRORS, ...``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..machine import isa
from ..machine.backends import CompiledProgram, compile, errors_of_many, run_many
from ..machine.cases import Cases
from .checkpoint import FITTER_STATE, CheckpointError, load_checkpoint, rng_from_state, rng_state, save_checkpoint
from .population import GPConfig, Individual, Population
from ..machine.program import Program

ErrorFn = Callable[[np.ndarray, np.ndarray], float]


def sad(pred: np.ndarray, y: np.ndarray) -> float:
    """Sum of absolute differences (the default error), exact: int64 terms (inputs within
    int32, as check_data makes them) summed as unsigned."""
    return float(np.abs(np.asarray(pred, np.int64) - np.asarray(y, np.int64)).astype(np.uint64)
                 .sum(dtype=np.uint64))


def sse(pred: np.ndarray, y: np.ndarray) -> float:
    """Sum of squared differences (as a float: large differences lose precision, not sign)."""
    d = (pred - y).astype(np.float64)
    return float(d @ d)


def max_abs(pred: np.ndarray, y: np.ndarray) -> float:
    """The largest absolute difference."""
    return float(np.abs(pred - y).max())


def misses(pred: np.ndarray, y: np.ndarray) -> float:
    """The number of cases not hit exactly."""
    return float(np.count_nonzero(pred != y))


#: The errors by name; each maps (predictions, targets), both int64 (n,), to a float >= 0
#: that is 0 exactly when every case is hit.
ERRORS: dict[str, ErrorFn] = {"sad": sad, "sse": sse, "max": max_abs, "misses": misses}

#: Default population parameters for batch fitting.  The robot's Table 1
#: values (36 individuals, crossover 100 %, mutation 5 %, 256 instructions,
#: half the operands constants) lose their diversity within a few hundred
#: tournaments on a fixed data set: the population fills with copies of a
#: trivial program such as ``r0 = x0``.  Measured on 3*x0 + x1*x1 (see
#: benchmarks/bench_engine.py), these find exact programs far more often:
#: a larger population, every child mutated and in its effective code,
#: crossover on one pair in five, short programs, few constants.
FIT_CONFIG = GPConfig(size=100, p_crossover=0.2, p_mutation=1.0, init_length=(2, 12),
                      max_length=32, p_immediate=0.1, effective_mutation=True)

#: Restart a population whose best error has not improved for this many
#: tournaments (measured on 3*x0 + x1*x1, 300 cases, seeds 0-19: exact in 15
#: of 20 within 20000 tournaments with it, 11 of 20 without; 18 of 20 within
#: 40000, the default budget).
RESTART_AFTER = 3000

#: Errors remembered by effective code before the memory starts afresh.
_SEEN_MAX = 200_000

#: The most input columns a program can take (registers r0..r7).
MAX_INPUTS = isa.N_REGISTERS


@dataclass
class FitResult:
    """The outcome of ``fit``."""

    program: Program
    """The best program found (as evolved, with its non-effective instructions)."""
    error: float
    """Its error on the data (0: exact)."""
    history: list[tuple[int, float]]
    """(tournament, best error) each time the best error improved."""
    tournaments: int
    """Tournaments run in total (over resumptions)."""
    evaluations: int
    """Individuals evaluated on all the cases (one whose effective code was seen before is
    not run again: its error is remembered)."""
    restarts: int
    """Populations restarted for lack of progress."""
    seconds: float
    """Wall-clock time of the fitting (this session only, when resumed)."""
    n_inputs: int
    """Input columns the program reads (r0..r(n_inputs-1))."""
    error_name: str = "sad"
    """Which error was minimised."""

    @property
    def found(self) -> bool:
        """Whether the program is exact on every case."""
        return self.error == 0

    def compile(self, backend: str = "auto") -> CompiledProgram:
        """The best program ready to run on ``backend``."""
        return compile(self.program, self.n_inputs, 1, backend=backend)

    def predict(self, X, backend: str = "auto") -> np.ndarray:
        """The program's output on the cases X, int32 (n,)."""
        return self.compile(backend)(np.asarray(X))[..., 0]


def check_data(X, y) -> tuple[np.ndarray, np.ndarray]:
    """X as int32 (n, k) with 1 <= k <= 8 and y as int64 (n,); ValueError/TypeError otherwise."""
    X = np.asarray(X)
    y = np.asarray(y)
    if X.dtype.kind not in "iu" or (X.dtype.kind == "u" and X.dtype.itemsize >= 8 and X.size and X.max() > 2**63):
        raise TypeError(f"X must hold integers, got dtype {X.dtype}")
    if y.dtype.kind not in "iu":
        raise TypeError(f"y must hold integers, got dtype {y.dtype}")
    if X.ndim == 1:
        X = X.reshape(-1, 1)
    if X.ndim != 2:
        raise ValueError(f"X must be 2-D (cases, inputs), got shape {X.shape}")
    n, k = X.shape
    if n == 0:
        raise ValueError("no cases: X is empty")
    if not 1 <= k <= MAX_INPUTS:
        raise ValueError(f"X has {k} input columns; a program reads 1 to {MAX_INPUTS} (registers r0..r7)")
    if y.shape != (n,):
        raise ValueError(f"y must have shape ({n},) to match X, got {y.shape}")
    if X.min() < -(2**31) or X.max() > 2**31 - 1:
        raise ValueError("X values must fit in 32-bit signed integers")
    if y.min() < -(2**31) or y.max() > 2**31 - 1:
        # a program's outputs are 32-bit: such a target can never be hit, and
        # refusing it keeps every error exact (no int64 difference can wrap)
        raise ValueError(f"y values must fit in 32-bit signed integers (a program's outputs are "
                         f"int32), got {y.min()}..{y.max()}")
    return np.ascontiguousarray(X, dtype=np.int32), y.astype(np.int64)


def _fingerprint(X: np.ndarray, y: np.ndarray) -> str:
    h = hashlib.sha256()
    h.update(str(X.shape).encode())
    h.update(X.tobytes())
    h.update(y.tobytes())
    return h.hexdigest()


class Fitter:
    """One fitting run with explicit state: ``step()`` runs one tournament.

    ``fit()`` is the convenient front end; this class is what it drives and
    what checkpoints hold (``state_dict`` / ``from_state_dict``).
    """

    def __init__(self, X, y, *, seed: int | None = 0, config: GPConfig | None = None,
                 error: str | ErrorFn = "sad", backend: str | None = None, n_populations: int = 1,
                 restart_after: int | None = RESTART_AFTER, migrate_every: int = 500,
                 rng: np.random.Generator | None = None, _init: bool = True):
        self.X, self.y = check_data(X, y)
        self.cases = Cases(self.X)   # prepared once: every evaluation meets the same cases
        self._y32 = self.y.astype(np.int32).reshape(-1, 1)
        cfg = config if config is not None else FIT_CONFIG
        if backend is not None:
            cfg = dataclasses.replace(cfg, backend=backend)
        self.config = cfg
        if isinstance(error, str):
            if error not in ERRORS:
                raise ValueError(f"unknown error {error!r}; choose from {sorted(ERRORS)} or pass a function")
            self.error_name, self.error_fn = error, ERRORS[error]
        elif callable(error):
            self.error_name, self.error_fn = getattr(error, "__name__", "custom"), error
        else:
            raise TypeError(f"error must be a name or a function, got {type(error).__name__}")
        if not isinstance(n_populations, int) or n_populations < 1:
            raise ValueError(f"n_populations must be an int >= 1, got {n_populations!r}")
        if restart_after is not None and restart_after < 1:
            raise ValueError(f"restart_after must be >= 1 or None, got {restart_after!r}")
        if migrate_every < 1:
            raise ValueError(f"migrate_every must be >= 1, got {migrate_every!r}")
        self.n_populations = n_populations
        self.restart_after = restart_after
        self.migrate_every = migrate_every
        self.seed = seed
        self.rng = rng if rng is not None else np.random.default_rng(seed)
        self.n_inputs = self.X.shape[1]
        self.tournaments = 0
        self.evaluations = 0
        self.restarts = 0
        self.best_error = math.inf
        self.best_program: Program | None = None
        self.history: list[tuple[int, float]] = []
        self.populations: list[Population] = []
        self._seen: dict[bytes, float] = {}  # effective code -> error
        self.last_improved: list[int] = []  # per population: tournament of its last improvement
        self.pop_best: list[float] = []  # per population: the best error it has seen since (re)start
        if _init:
            for _ in range(n_populations):
                self.populations.append(Population(self.n_inputs, 1, cfg, self.rng))
                self.last_improved.append(0)
                self.pop_best.append(math.inf)

    # ---- one tournament -----------------------------------------------
    def _key(self, ind: Individual) -> bytes:
        # most children differ from a parent only in code that cannot reach
        # the output: the same effective code has the same error
        return ind.fn.words.tobytes() if self.config.effective else ind.program.words.tobytes()

    def _remember(self, key: bytes, e: float) -> float:
        if e != e:  # NaN: the worst
            e = math.inf
        if len(self._seen) >= _SEEN_MAX:
            self._seen.clear()
        self._seen[key] = e
        return e

    def error_of(self, ind: Individual) -> float:
        """The individual's error on all the cases (measured once: the cases never change)."""
        return self.errors_of([ind])[0]

    def errors_of(self, inds: list[Individual]) -> list[float]:
        """The errors of several individuals; those not yet measured run together on the
        prepared cases, in one native call where the backend allows (sad: in C, exactly)."""
        out: list[float | None] = [None] * len(inds)
        todo: dict[bytes, list[int]] = {}
        for i, ind in enumerate(inds):
            if ind.fitness is not None:
                out[i] = -ind.fitness
                continue
            key = self._key(ind)
            e = self._seen.get(key)
            if e is None:
                todo.setdefault(key, []).append(i)
            else:
                out[i] = e
        if todo:
            keys = list(todo)
            fns = [inds[todo[k][0]].fn for k in keys]
            if self.error_fn is sad:
                errs = [float(e) for e in errors_of_many(fns, self.cases, self._y32)]
            else:
                preds = run_many(fns, self.cases)[:, :, 0].astype(np.int64)
                errs = [float(self.error_fn(p, self.y)) for p in preds]
            for k, e in zip(keys, errs):
                e = self._remember(k, e)
                for i in todo[k]:
                    out[i] = e
        for ind, e in zip(inds, out):
            self.evaluations += 1
            ind.fitness = -e
        return out  # type: ignore[return-value]

    def step(self) -> None:
        """One tournament in the population whose turn it is, then migration and restarts."""
        k = self.tournaments % self.n_populations
        pop = self.populations[k]
        self.tournaments += 1
        t = self.tournaments
        # pop.tournament, with the four contestants evaluated together
        idx = pop.select(self.rng)
        errs = self.errors_of([pop.individuals[i] for i in idx])
        res = pop.replace(idx, [-e for e in errs], self.rng)
        for i in res.winners:
            e = -pop.individuals[i].fitness
            if e < self.pop_best[k]:
                self.pop_best[k] = e
                self.last_improved[k] = t
            if e < self.best_error:
                self.best_error = e
                self.best_program = pop.individuals[i].program
                self.history.append((t, e))
        if self.n_populations > 1 and t % self.migrate_every == 0:
            self._migrate()
        if self.restart_after is not None and t - self.last_improved[k] >= self.restart_after \
                and self.best_error > 0:
            self.populations[k] = Population(self.n_inputs, 1, self.config, self.rng)
            self.pop_best[k] = math.inf
            self.last_improved[k] = t
            self.restarts += 1

    def _migrate(self) -> None:
        """The best of each population replaces a random individual of the next (a ring)."""
        bests = [pop.best() for pop in self.populations]
        for k, b in enumerate(bests):
            if b is None:
                continue
            dest = self.populations[(k + 1) % self.n_populations]
            j = int(self.rng.integers(len(dest)))
            ind = dest._birth(b.program, (b.id,), b.fn)
            ind.fitness = b.fitness
            dest.individuals[j] = ind

    @property
    def done(self) -> bool:
        """Whether an exact program has been found."""
        return self.best_error == 0

    def result(self, seconds: float = 0.0) -> FitResult:
        """The best so far as a FitResult."""
        if self.best_program is None:
            raise RuntimeError("no tournament has been run yet")
        return FitResult(self.best_program, self.best_error, list(self.history), self.tournaments,
                         self.evaluations, self.restarts, seconds, self.n_inputs, self.error_name)

    # ---- checkpoints --------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to go on (JSON-able); the data is identified by a fingerprint."""
        return {
            "kind": "cgps.Fitter",
            "data_sha256": _fingerprint(self.X, self.y),
            "error": self.error_name,
            "seed": self.seed,
            "n_populations": self.n_populations,
            "restart_after": self.restart_after,
            "migrate_every": self.migrate_every,
            "config": self.config.to_dict(),
            "rng": rng_state(self.rng),
            "tournaments": self.tournaments,
            "evaluations": self.evaluations,
            "restarts": self.restarts,
            "best_error": self.best_error,
            "best_program": None if self.best_program is None else self.best_program.words.tolist(),
            "history": [list(h) for h in self.history],
            "last_improved": list(self.last_improved),
            "pop_best": list(self.pop_best),
            "populations": [p.state_dict() for p in self.populations],
        }

    @classmethod
    def from_state_dict(cls, d: dict[str, Any], X, y, *, error: str | ErrorFn | None = None,
                        backend: str | None = None) -> "Fitter":
        """The run ``d`` describes, on the same data X, y (checked by fingerprint)."""
        if d.get("kind") != "cgps.Fitter":
            raise CheckpointError("the checkpoint does not hold a fitting run")
        if error is None:
            error = d["error"]
            if error not in ERRORS:
                raise CheckpointError(f"the run used the custom error {error!r}: pass it as error=")
        cfg = GPConfig.from_dict(d["config"])
        f = cls(X, y, seed=d["seed"], config=cfg, error=error, backend=backend,
                n_populations=d["n_populations"], restart_after=d["restart_after"],
                migrate_every=d["migrate_every"], rng=rng_from_state(d["rng"]), _init=False)
        if _fingerprint(f.X, f.y) != d["data_sha256"]:
            raise CheckpointError("the checkpoint was made on other data (fingerprint mismatch)")
        f.tournaments = int(d["tournaments"])
        f.evaluations = int(d["evaluations"])
        f.restarts = int(d["restarts"])
        f.best_error = float(d["best_error"])
        bp = d["best_program"]
        f.best_program = None if bp is None else Program(np.asarray(bp, dtype=np.int64))
        f.history = [(int(t), float(e)) for t, e in d["history"]]
        f.last_improved = [int(t) for t in d["last_improved"]]
        f.pop_best = [float(e) for e in d["pop_best"]]
        f.populations = [Population.from_state_dict(p, backend=backend) for p in d["populations"]]
        return f


def fit(X, y, *, tournaments: int | None = None, generations: int | None = None, seed: int | None = 0,
        error: str | ErrorFn = "sad", backend: str = "auto", config: GPConfig | None = None,
        n_populations: int = 1, restart_after: int | None = RESTART_AFTER, migrate_every: int = 500,
        progress: bool = True, checkpoint: str | Path | None = None, checkpoint_every: int = 5000,
        resume: bool = False, stop: Callable[[], bool] | None = None) -> FitResult:
    """Evolve a program mapping the integer columns of X (at most 8) to the integer target y.

    The budget is ``tournaments`` (default 40000) or ``generations`` (one
    generation is ``config.size / 2`` tournaments: as many births as
    individuals); either counts from the start of the run, resumptions
    included.  ``error`` is "sad" (sum of absolute differences, the default),
    "sse", "max", "misses" or a function (pred, y) -> float >= 0, both int64.
    The search stops early when the error is 0.

    ``config`` defaults to FIT_CONFIG (``backend`` overrides its backend);
    ``restart_after`` tournaments without improvement restart a population
    (None: never); ``n_populations`` populations take turns, the best of
    each moving to the next every ``migrate_every`` tournaments.

    With ``checkpoint`` the run's state is saved there every
    ``checkpoint_every`` tournaments and at the end; with ``resume=True`` and
    an existing checkpoint the run goes on from it, giving exactly the run
    that would have happened without the stop.  ``stop()``, asked between
    tournaments, ends the run early when it returns True (the checkpoint is
    saved as at the end).
    """
    if tournaments is not None and generations is not None:
        raise ValueError("give tournaments or generations, not both")
    cfg = config if config is not None else FIT_CONFIG
    for name, v in (("tournaments", tournaments), ("generations", generations), ("seed", seed)):
        if v is not None and (not isinstance(v, (int, np.integer)) or isinstance(v, (bool, np.bool_))):
            raise TypeError(f"{name} must be an integer, got {type(v).__name__} {v!r}")
    if seed is not None and seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    if generations is not None:
        budget = int(generations) * max(1, cfg.size // 2)
    else:
        budget = 40000 if tournaments is None else int(tournaments)
    if budget < 1:
        raise ValueError(f"the budget must be at least 1 tournament, got {budget}")
    if checkpoint_every < 1:
        raise ValueError(f"checkpoint_every must be >= 1, got {checkpoint_every}")
    fitter = None
    if resume and checkpoint is not None and Path(checkpoint).exists():
        state = load_checkpoint(checkpoint, FITTER_STATE)
        if isinstance(error, str) and state.get("error") != error:
            raise CheckpointError(f"the checkpointed run minimises {state.get('error')!r}, not {error!r}")
        fitter = Fitter.from_state_dict(state, X, y, error=None if isinstance(error, str) else error,
                                        backend=backend)
    if fitter is None:
        fitter = Fitter(X, y, seed=seed, config=cfg, error=error, backend=backend,
                        n_populations=n_populations, restart_after=restart_after,
                        migrate_every=migrate_every)
    start = time.perf_counter()
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=budget, initial=fitter.tournaments, unit="tournament", desc="cgps fit",
                   dynamic_ncols=True)
    try:
        shown = math.inf
        while fitter.tournaments < budget and not fitter.done and not (stop is not None and stop()):
            fitter.step()
            if checkpoint is not None and fitter.tournaments % checkpoint_every == 0:
                save_checkpoint(checkpoint, fitter.state_dict())
            if bar is not None and (fitter.tournaments % 256 == 0 or fitter.done):
                bar.update(fitter.tournaments - bar.n)
                if fitter.best_error != shown:
                    shown = fitter.best_error
                    bar.set_postfix(error=f"{shown:g}", refresh=False)
    finally:
        if bar is not None:
            bar.update(fitter.tournaments - bar.n)
            bar.close()
    if checkpoint is not None:
        save_checkpoint(checkpoint, fitter.state_dict())
    return fitter.result(time.perf_counter() - start)
