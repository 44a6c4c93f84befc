"""Populations of compiled programs and the paper's steady-state tournament of four.

The tournament follows "Compiling Genetic Programming" in the paper: four
individuals of one population are drawn at random, each is evaluated in
whatever situation comes (stochastic sampling), individual 1 meets 2 and 3
meets 4, and the winners' offspring (crossover, then mutation) replace the
losers in place.  ``select`` + ``replace`` is the ask/tell form for a caller
that evaluates the four itself (the on-line controller, one sensor frame at
a time); ``tournament`` does all three with an ``evaluate`` callback (batch
fitting, all cases at once).  Randomness enters only through the
``np.random.Generator`` passed to each call.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, Iterator, NamedTuple, Sequence

import numpy as np

from .. import common
from ..machine import isa
from ..machine.backends import BACKENDS, CompiledProgram, compile
from ..machine.program import Program, random_words
from .variation import crossover_points, mutate

#: Individuals per tournament: "Tournament selection, size 4" (Table 1).
TOURNAMENT_SIZE = 4
#: The largest population (Table 1's is 36): a bound, so that a bad size is refused, not a hang.
MAX_SIZE = 100_000

_U32 = np.dtype(np.uint32)

#: Uniforms one replace() uses: 2 tie coins, crossover, 2 mutation coins, 4 crossover points.
_REPLACE_DRAWS = 9

#: Version of the layout of ``Population.state_dict()``.
STATE_VERSION = 1


@dataclass(frozen=True)
class GPConfig:
    """The parameters of one population; the defaults are the paper's Table 1."""

    size: int = 36
    """Number of individuals ("Maximum population size: 36", Table 1)."""
    p_crossover: float = 1.0
    """Probability that a pair of winners is crossed over ("Crossover probability: 100 percent", Table 1)."""
    p_mutation: float = 0.05
    """Probability that each child is mutated ("Mutation probability: 5 percent", Table 1)."""
    init_length: tuple[int, int] = (4, 32)
    """Inclusive range of the lengths of the random initial programs (our choice)."""
    max_length: int = isa.MAX_LENGTH
    """Longest program, in instructions ("Maximum number of instructions: 256", Table 1)."""
    n_registers: int = isa.N_REGISTERS
    """Registers r0..r(n-1) that random code and mutation use (the machine has 8)."""
    imm_max: int = isa.IMM_MAX
    """Largest constant ("Integers from 0 to 8191", Table 1)."""
    p_immediate: float = 0.5
    """Probability that a random instruction takes a constant rather than a register."""
    backend: str = "auto"
    """Backend every individual is compiled for when born (see cgps.compile)."""
    effective: bool = True
    """Compile only the effective instructions (those that can reach the outputs)."""
    ops: tuple[int, ...] = tuple(range(len(isa.OPS)))
    """Operators random code and mutation use (Table 1: all eight)."""
    effective_mutation: bool = False
    """Mutate only effective instructions (when there are some); the paper mutates any."""
    replace_margin: float = 0.0
    """A match's loser is replaced only if the winner scored more than this above it; a closer
    match is a draw: the loser keeps its place (with the fitness it scored) and its child is not
    born.  0: every loser is replaced (the paper).  Opt-in, for populations whose single
    evaluations are noisy: a converged population stops churning on noise and selects again as
    soon as its contestants differ by more (a collision), docs/results.md "Adaptation, session 6"."""

    def __post_init__(self) -> None:
        def bad(msg: str) -> None:
            raise ValueError(f"GPConfig: {msg}")

        if not isinstance(self.size, int) or isinstance(self.size, bool) \
                or not TOURNAMENT_SIZE <= self.size <= MAX_SIZE:
            bad(f"size must be an int {TOURNAMENT_SIZE}..{MAX_SIZE}, got {self.size!r}")
        for name in ("p_crossover", "p_mutation", "p_immediate"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0.0 <= v <= 1.0:
                bad(f"{name} must be a probability in [0, 1], got {v!r}")
        if not 1 <= self.max_length <= isa.MAX_LENGTH:
            bad(f"max_length must be 1..{isa.MAX_LENGTH}, got {self.max_length!r}")
        lo, hi = self.init_length
        if not 1 <= lo <= hi <= self.max_length:
            bad(f"init_length must be (lo, hi) with 1 <= lo <= hi <= max_length, got {self.init_length!r}")
        if not 1 <= self.n_registers <= isa.N_REGISTERS:
            bad(f"n_registers must be 1..{isa.N_REGISTERS}, got {self.n_registers!r}")
        if not 0 <= self.imm_max <= isa.IMM_MAX:
            bad(f"imm_max must be 0..{isa.IMM_MAX}, got {self.imm_max!r}")
        if self.backend not in BACKENDS + ("auto",):
            bad(f"backend must be one of {list(BACKENDS) + ['auto']}, got {self.backend!r}")
        m = self.replace_margin
        if not isinstance(m, (int, float)) or isinstance(m, bool) or not 0.0 <= m < math.inf:
            bad(f"replace_margin must be a finite number >= 0, got {m!r}")
        if not self.ops or any(not 0 <= o < len(isa.OPS) for o in self.ops) or len(set(self.ops)) != len(self.ops):
            bad(f"ops must be distinct opcodes 0..{len(isa.OPS) - 1}, got {self.ops!r}")

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (tuples become lists); ``GPConfig.from_dict`` reverses it."""
        return common.to_dict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "GPConfig":
        """The config ``to_dict`` wrote; missing fields take their defaults, unknown names are refused."""
        return common.from_dict(cls, d)


@dataclass(eq=False)
class Individual:
    """One member of a population: its program, its code compiled at birth, its last fitness."""

    program: Program
    """The genome."""
    fn: CompiledProgram
    """``program`` compiled once, when the individual was born: ``fn(x) -> outputs``."""
    id: int
    """Unique within its population (never reused)."""
    born: int
    """The population's tournament counter at birth (0: the initial population)."""
    fitness: float | None = None
    """The last fitness measured (higher is better); None until evaluated."""
    parents: tuple[int, ...] = ()
    """The ids of the winners it descends from (empty for the initial population)."""

    def __repr__(self) -> str:
        return (f"Individual(id={self.id}, born={self.born}, fitness={self.fitness}, "
                f"length={len(self.program)})")


class TournamentResult(NamedTuple):
    """What one tournament did; indices are positions in ``Population.individuals``."""

    indices: tuple[int, int, int, int]
    """The four contestants, in match order: (1, 2) and (3, 4)."""
    fitnesses: tuple[float, float, float, float]
    """Their fitnesses, in the same order."""
    winners: tuple[int, int]
    """The winner of each match (indices)."""
    losers: tuple[int, int]
    """The loser of each match (indices), where the children now live."""
    children: tuple[int, int]
    """The ids of the two children (child k replaced losers[k])."""


def _key(f: float) -> float:
    # NaN never wins a match
    return -math.inf if f != f else f


def _matches(idx, fits, coin1: float, coin2: float):
    """(winner, loser, winner's fitness) of match 1 (idx[0] vs idx[1]) and match 2 (idx[2] vs idx[3]).

    Higher fitness wins; a tie goes to the first with a coin below 0.5; NaN never wins.
    """
    a, b, c, d = idx
    fa, fb, fc, fd = fits
    ka, kb, kc, kd = fa, fb, fc, fd
    if ka != ka or kb != kb or kc != kc or kd != kd:  # some NaN: it never wins
        ka, kb, kc, kd = _key(fa), _key(fb), _key(fc), _key(fd)
    m1 = (a, b, fa) if ka > kb or (ka == kb and coin1 < 0.5) else (b, a, fb)
    m2 = (c, d, fc) if kc > kd or (kc == kd and coin2 < 0.5) else (d, c, fd)
    return m1, m2


class Population:
    """A population of ``config.size`` individuals for programs of ``n_inputs -> n_outputs``."""

    def __init__(self, n_inputs: int, n_outputs: int = 1, config: GPConfig | None = None,
                 rng: np.random.Generator | None = None, *,
                 programs: Sequence[Program] | None = None):
        """Random initial programs from ``rng`` (lengths in ``config.init_length``).

        Alternatively ``programs`` gives the initial programs (exactly
        ``config.size`` of them) and no rng is needed.
        """
        self.config = config if config is not None else GPConfig()
        if not isinstance(self.config, GPConfig):
            raise TypeError(f"config must be a GPConfig, got {type(self.config).__name__}")
        for name, v in (("n_inputs", n_inputs), ("n_outputs", n_outputs)):
            if not isinstance(v, (int, np.integer)) or not 1 <= v <= isa.N_REGISTERS:
                raise ValueError(f"{name} must be an int 1..{isa.N_REGISTERS}, got {v!r}")
        self.n_inputs = int(n_inputs)
        self.n_outputs = int(n_outputs)
        self.tournaments = 0
        """Tournaments done so far."""
        self.next_id = 0
        """The id the next individual born gets."""
        self.individuals: list[Individual] = []
        self._prefetch: tuple[tuple[int, ...], list[float]] | None = None  # select()'s draws for replace()
        cfg = self.config
        self._eff_out = self.n_outputs if cfg.effective_mutation else None
        if programs is None:
            if not isinstance(rng, np.random.Generator):
                raise TypeError(f"Population needs rng, a np.random.Generator, for its random programs; "
                                f"got {type(rng).__name__}")
            programs = [self._random_program(rng) for _ in range(cfg.size)]
        else:
            programs = list(programs)
            if len(programs) != cfg.size:
                raise ValueError(f"programs: expected config.size={cfg.size}, got {len(programs)}")
            for p in programs:
                if not isinstance(p, Program):
                    raise TypeError(f"programs must be cgps.Program, got {type(p).__name__}")
                if len(p) > cfg.max_length:
                    raise ValueError(f"a program of {len(p)} instructions exceeds max_length={cfg.max_length}")
        for p in programs:
            self.individuals.append(self._birth(p, ()))

    # ---- births -------------------------------------------------------
    def _random_program(self, rng: np.random.Generator) -> Program:
        """One random initial program (its length drawn from ``config.init_length``)."""
        cfg = self.config
        lo, hi = cfg.init_length
        n = int(rng.integers(lo, hi + 1))
        return Program._trusted(random_words(rng, n, n_registers=cfg.n_registers, p_immediate=cfg.p_immediate,
                                             imm_max=cfg.imm_max, ops=cfg.ops))

    def reseed(self, positions: Sequence[int], rng: np.random.Generator) -> list[int]:
        """Put new random programs (drawn as the initial ones are) at ``positions``: individuals
        with no parents and no fitness, born now; their ids.  Diversity back in a converged
        population (docs/results.md, "Adaptation, session 7")."""
        n = len(self.individuals)
        places = [int(i) for i in positions]
        if any(not 0 <= i < n for i in places) or len(set(places)) != len(places):
            raise ValueError(f"reseed: positions must be distinct indices 0..{n - 1}, got {list(positions)!r}")
        ids = []
        for i in places:
            self.individuals[i] = self._birth(self._random_program(rng), ())
            ids.append(self.individuals[i].id)
        return ids

    def compile(self, program: Program) -> CompiledProgram:
        """``program`` compiled the way this population compiles its individuals."""
        return compile(program, self.n_inputs, self.n_outputs, backend=self.config.backend,
                       effective=self.config.effective)

    def _birth(self, program: Program, parents: tuple[int, ...],
               fn: CompiledProgram | None = None) -> Individual:
        if fn is None:
            fn = self.compile(program)
        ind = Individual(program, fn, self.next_id, self.tournaments, None, parents)
        self.next_id += 1
        return ind

    # ---- access -------------------------------------------------------
    def __len__(self) -> int:
        return len(self.individuals)

    def __iter__(self) -> Iterator[Individual]:
        return iter(self.individuals)

    def __getitem__(self, i: int) -> Individual:
        return self.individuals[i]

    def best(self) -> Individual | None:
        """The individual with the highest last fitness (the first such); None if none was evaluated."""
        best = None
        for ind in self.individuals:
            if ind.fitness is not None and (best is None or _key(ind.fitness) > _key(best.fitness)):
                best = ind
        return best

    def __repr__(self) -> str:
        return (f"<Population {len(self)} x {self.n_inputs}->{self.n_outputs}, "
                f"{self.tournaments} tournaments>")

    # ---- the tournament -----------------------------------------------
    def select(self, rng: np.random.Generator) -> tuple[int, int, int, int]:
        """Four distinct indices, uniformly at random, for one tournament.

        One draw from rng serves the whole tournament: the 4 uniforms of the
        selection and the 9 that ``replace`` uses when it is called next with
        these indices (kept in the population, and in its state_dict).
        """
        n = len(self.individuals)
        u = rng.random(TOURNAMENT_SIZE + _REPLACE_DRAWS).tolist()
        u0, u1, u2, u3 = u[:TOURNAMENT_SIZE]
        # the k-th draw is uniform over the n-k positions left: it skips over
        # those already taken, in increasing order (int(u*m) < m for u < 1)
        i0 = int(u0 * n)
        i1 = int(u1 * (n - 1))
        i1 += i1 >= i0
        lo, hi = (i0, i1) if i0 < i1 else (i1, i0)
        i2 = int(u2 * (n - 2))
        i2 += i2 >= lo
        i2 += i2 >= hi
        a, b, c = sorted((i0, i1, i2))
        i3 = int(u3 * (n - 3))
        i3 += i3 >= a
        i3 += i3 >= b
        i3 += i3 >= c
        idx = (i0, i1, i2, i3)
        self._prefetch = (idx, u[TOURNAMENT_SIZE:])
        return idx

    def replace(self, indices: Sequence[int], fitnesses: Sequence[float],
                rng: np.random.Generator) -> TournamentResult:
        """Settle one tournament whose four contestants scored ``fitnesses`` (higher is better).

        Match 1 is indices[0] vs indices[1], match 2 indices[2] vs indices[3];
        a tie is settled by a coin from rng, and NaN always loses.  The winners
        keep their places and get their fitness; the two children (crossover
        with p_crossover, else copies; each then mutated with p_mutation)
        replace the losers in place, with fitness None.  With ``config.replace_margin``
        a match won by that much or less is a draw: its loser stays (and gets its
        fitness), its child is not born and its id in the result is -1.
        """
        (a, b, c, d), (fa, fb, fc, fd) = self._contestants(indices, fitnesses)
        u = self._replace_draws((a, b, c, d), rng)
        (w1, l1, f1), (w2, l2, f2) = _matches((a, b, c, d), (fa, fb, fc, fd), u[0], u[1])
        p1, p2 = self.individuals[w1], self.individuals[w2]
        p1.fitness, p2.fitness = f1, f2
        self.tournaments += 1
        k1, k2 = self._offspring(p1.program.words, p2.program.words, u, rng)
        if self.config.replace_margin > 0:
            return self._replace_clear((a, b, c, d), (fa, fb, fc, fd), (w1, w2), (l1, l2), (p1, p2), (k1, k2))
        nid = self._births((l1, l2), (p1, p2), (k1, k2))
        return TournamentResult((a, b, c, d), (fa, fb, fc, fd), (w1, w2), (l1, l2), (nid, nid + 1))

    def _replace_clear(self, idx, fits, winners, losers, parents, children) -> TournamentResult:
        """``replace``'s births with ``replace_margin``: only a clearly beaten loser is replaced."""
        fit = dict(zip(idx, fits))
        ids = [-1, -1]
        for k, (w, l) in enumerate(zip(winners, losers)):
            if _key(fit[w]) - _key(fit[l]) > self.config.replace_margin:  # NaN loser: inf, replaced
                ids[k] = self._births((l,), (parents[k], parents[1 - k]), (children[k],))
            else:
                self.individuals[l].fitness = fit[l]
        return TournamentResult(tuple(idx), tuple(fits), tuple(winners), tuple(losers), (ids[0], ids[1]))

    def _contestants(self, indices, fitnesses) -> tuple[tuple[int, ...], tuple[float, ...]]:
        """The four indices (distinct, in range) and fitnesses of a tournament, as ints and floats."""
        n = len(self.individuals)
        try:
            a, b, c, d = indices
            fa, fb, fc, fd = fitnesses
        except (TypeError, ValueError):
            raise ValueError(f"a tournament has {TOURNAMENT_SIZE} contestants: got {indices!r} "
                             f"and fitnesses {fitnesses!r}") from None
        if (a == b or a == c or a == d or b == c or b == d or c == d
                or not (0 <= a < n and 0 <= b < n and 0 <= c < n and 0 <= d < n)):
            raise ValueError(f"indices must be 4 distinct positions in 0..{n - 1}, got {tuple(indices)}")
        return (int(a), int(b), int(c), int(d)), (float(fa), float(fb), float(fc), float(fd))

    def _replace_draws(self, idx: tuple[int, ...], rng: np.random.Generator) -> list[float]:
        """The 9 uniforms one replacement uses: 2 coins for ties, the crossover coin, 2 mutation
        coins, 4 crossover points.

        ``select`` draws them with the selection, in one call to rng, and keeps
        them for the ``replace`` of the same four indices (and in state_dict,
        so a resume between the two is exact); a replace of other indices, or
        one with no select before it, draws its own.
        """
        pf, self._prefetch = self._prefetch, None
        if pf is not None and pf[0] == idx:
            return pf[1]
        return rng.random(_REPLACE_DRAWS).tolist()

    def _offspring(self, x1: np.ndarray, x2: np.ndarray, u: list[float], rng: np.random.Generator):
        """The two children's words from the winners' ``x1``, ``x2`` (None: an unchanged clone)."""
        cfg = self.config
        if u[2] < cfg.p_crossover:
            i0, i1, j0, j1 = crossover_points(x1.shape[0], x2.shape[0], u[5:9], cfg.max_length)
            # bytes slicing is a memcpy and frombuffer makes no copy: cheaper
            # than numpy slicing and concatenate for arrays this small
            # (both children in one buffer, seen through two read-only views)
            b1, b2 = x1.tobytes(), x2.tobytes()
            n1 = x1.shape[0] - (i1 - i0) + (j1 - j0)
            i0, i1, j0, j1 = 4 * i0, 4 * i1, 4 * j0, 4 * j1
            both = np.frombuffer(b"".join((b1[:i0], b2[j0:j1], b1[i1:], b2[:j0], b1[i0:i1], b2[j1:])), _U32)
            k1, k2 = both[:n1], both[n1:]
        else:
            k1 = k2 = None  # clones of the winners, unless mutated below
        if u[3] < cfg.p_mutation:
            k1 = mutate(x1 if k1 is None else k1, rng, n_registers=cfg.n_registers,
                        imm_max=cfg.imm_max, ops=cfg.ops, effective_outputs=self._eff_out)
        if u[4] < cfg.p_mutation:
            k2 = mutate(x2 if k2 is None else k2, rng, n_registers=cfg.n_registers,
                        imm_max=cfg.imm_max, ops=cfg.ops, effective_outputs=self._eff_out)
        return k1, k2

    def _births(self, places, parents, children) -> int:
        """Put the children in the losers' places; returns the first child's id.

        Inline rather than through ``_birth``: this is the hot path.  An
        unchanged clone (None) shares its parent's program and compiled code.
        """
        t, nid = self.tournaments, self.next_id
        ids = (parents[0].id, parents[1].id)
        for k, (place, parent, words) in enumerate(zip(places, parents, children)):
            if words is None:
                prog, fn = parent.program, parent.fn
            else:
                prog = Program._trusted(words)
                fn = self.compile(prog)
            self.individuals[place] = Individual(prog, fn, nid + k, t, None, ids)
        self.next_id = nid + len(places)
        return nid

    def score(self, indices: Sequence[int], fitnesses: Sequence[float]) -> None:
        """Record a tournament's fitnesses without breeding (learning switched off: a control run)."""
        for i, f in zip(indices, fitnesses):
            self.individuals[int(i)].fitness = float(f)
        self._prefetch = None

    def tournament(self, evaluate: Callable[[Individual], float],
                   rng: np.random.Generator) -> TournamentResult:
        """One tournament cycle: select four, ``evaluate`` each in turn, replace the losers."""
        idx = self.select(rng)
        fits = [float(evaluate(self.individuals[i])) for i in idx]
        return self.replace(idx, fits, rng)

    # ---- checkpoints --------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to rebuild this population (JSON-able); rngs are the caller's."""
        return {
            "kind": "cgps.Population",
            "version": STATE_VERSION,
            "n_inputs": self.n_inputs,
            "n_outputs": self.n_outputs,
            "config": self.config.to_dict(),
            "tournaments": self.tournaments,
            "next_id": self.next_id,
            "prefetch": None if self._prefetch is None else
            {"indices": list(self._prefetch[0]), "u": list(self._prefetch[1])},
            "individuals": [
                {"words": ind.program.words.tolist(), "fitness": ind.fitness, "id": ind.id,
                 "born": ind.born, "parents": list(ind.parents)}
                for ind in self.individuals
            ],
        }

    @classmethod
    def from_state_dict(cls, d: dict[str, Any], *, backend: str | None = None) -> "Population":
        """The population ``state_dict`` described, its programs validated and compiled anew.

        ``backend`` overrides the configured one (e.g. resuming on a machine
        without the JIT); outputs are the same on every backend.
        """
        if d.get("kind") != "cgps.Population":
            raise ValueError("not a Population state dict")
        if d.get("version") != STATE_VERSION:
            raise ValueError(f"Population state version {d.get('version')!r} is not {STATE_VERSION}")
        cfg = GPConfig.from_dict(d["config"])
        if backend is not None:
            cfg = dataclasses.replace(cfg, backend=backend)
        entries = d["individuals"]
        if len(entries) != cfg.size:
            raise ValueError(f"Population state has {len(entries)} individuals, config.size is {cfg.size}")
        programs = [Program(np.asarray(e["words"], dtype=np.int64)) for e in entries]
        pop = cls(d["n_inputs"], d["n_outputs"], cfg, programs=programs)
        for ind, e in zip(pop.individuals, entries):
            ind.id = int(e["id"])
            ind.born = int(e["born"])
            ind.fitness = None if e["fitness"] is None else float(e["fitness"])
            ind.parents = tuple(int(p) for p in e.get("parents", ()))
        pop.tournaments = int(d["tournaments"])
        pop.next_id = int(d["next_id"])
        pf = d.get("prefetch")
        if pf is not None:
            pop._prefetch = (tuple(int(i) for i in pf["indices"]), [float(v) for v in pf["u"]])
        return pop
