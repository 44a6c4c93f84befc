"""Populations and the tournament of four: configuration, bookkeeping, rates, determinism, state."""

import dataclasses
import json
import math

import numpy as np
import pytest

import cgps
from cgps import Program
from cgps.gp import population as P
from cgps.gp.population import GPConfig, Individual, Population, TournamentResult

NP = GPConfig(backend="numpy")


def binomial_ok(count: int, n: int, p: float, k: float = 5.0) -> bool:
    """count is within k standard deviations of Binomial(n, p) (k=5: a false alarm ~ 6e-7)."""
    sd = math.sqrt(n * p * (1 - p))
    return abs(count - n * p) <= k * sd + 1


def test_config_defaults_are_table_1():
    cfg = GPConfig()
    assert cfg.size == 36 and cfg.p_crossover == 1.0 and cfg.p_mutation == 0.05
    assert cfg.max_length == 256 and cfg.imm_max == 8191 and cfg.n_registers == 8
    assert cfg.init_length == (4, 32) and cfg.backend == "auto" and cfg.effective is True
    assert cfg.ops == tuple(range(8))
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.size = 10  # type: ignore[misc]
    assert GPConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg


@pytest.mark.parametrize("bad", [dict(size=3), dict(p_crossover=1.5), dict(p_mutation=-0.1),
                                 dict(max_length=257), dict(init_length=(0, 4)),
                                 dict(init_length=(10, 300)), dict(n_registers=9),
                                 dict(imm_max=8192), dict(backend="gpu"), dict(ops=(1, 1)),
                                 dict(ops=(8,)), dict(replace_margin=-1.0),
                                 dict(replace_margin=float("inf")), dict(replace_margin=True)])
def test_config_rejects_bad_values(bad):
    with pytest.raises(ValueError, match="GPConfig"):
        GPConfig(**bad)


def test_initial_population():
    rng = np.random.default_rng(1)
    pop = Population(3, 1, NP, rng)
    assert len(pop.individuals) == 36
    assert len({ind.id for ind in pop}) == 36
    x = rng.integers(-100, 100, (10, 3), dtype=np.int32)
    for ind in pop:
        assert isinstance(ind, Individual) and ind.born == 0 and ind.fitness is None
        assert 4 <= len(ind.program) <= 32
        Program(ind.program.words)
        ref = cgps.compile(ind.program, 3, 1, backend="python")(x)
        assert np.array_equal(ind.fn(x), ref)
    assert pop.best() is None
    assert pop.tournaments == 0


def test_population_arguments():
    rng = np.random.default_rng(0)
    with pytest.raises(TypeError, match="rng"):
        Population(2, 1, NP)
    with pytest.raises(ValueError, match="n_inputs"):
        Population(9, 1, NP, rng)
    with pytest.raises(ValueError, match="config.size"):
        Population(2, 1, NP, programs=[Program.random(rng, 4)] * 5)
    progs = [Program.random(rng, 4) for _ in range(36)]
    pop = Population(2, 1, NP, programs=progs)
    assert [ind.program for ind in pop] == progs


def test_select_gives_four_distinct_uniform_indices():
    rng = np.random.default_rng(2)
    pop = Population(2, 1, dataclasses.replace(NP, size=10), rng)
    n = 20000
    counts = np.zeros(10, int)
    positions = np.zeros((4, 10), int)
    for _ in range(n):
        idx = pop.select(rng)
        assert len(set(idx)) == 4 and all(0 <= i < 10 for i in idx)
        counts[list(idx)] += 1
        positions[range(4), list(idx)] += 1
    for c in counts:  # each individual is in a tournament with probability 4/10
        assert binomial_ok(int(c), n, 0.4)
    for row in positions:  # and in each slot with probability 1/10
        for c in row:
            assert binomial_ok(int(c), n, 0.1)


def test_replace_bookkeeping():
    rng = np.random.default_rng(3)
    pop = Population(2, 1, NP, rng)
    before = list(pop.individuals)
    res = pop.replace((5, 9, 20, 3), [1.0, 2.0, -4.0, -5.0], rng)
    assert isinstance(res, TournamentResult)
    assert res.indices == (5, 9, 20, 3) and res.fitnesses == (1.0, 2.0, -4.0, -5.0)
    assert res.winners == (9, 20) and res.losers == (5, 3)
    assert pop.tournaments == 1
    after = pop.individuals
    for i in range(36):
        if i in (5, 3):
            assert after[i] is not before[i]
        else:
            assert after[i] is before[i]  # winners and bystanders untouched
    assert after[9].fitness == 2.0 and after[20].fitness == -4.0
    assert before[9].program is after[9].program
    c1, c2 = after[5], after[3]
    assert (c1.id, c2.id) == res.children and c1.id == 36 and c2.id == 37
    assert c1.born == c2.born == 1 and c1.fitness is None and c2.fitness is None
    assert c1.parents == c2.parents == (before[9].id, before[20].id)
    # crossover conserves instructions (p_mutation may have changed one word)
    total = len(before[9].program) + len(before[20].program)
    assert len(c1.program) + len(c2.program) == total


def test_replace_margin_makes_a_close_match_a_draw():
    # the same tournament with and without the margin: match 1 won by 1.0 (a draw at margin 2),
    # match 2 by 9.0 (replaced either way)
    fits = [1.0, 2.0, 4.0, -5.0]
    plain, rng_p = Population(2, 1, NP, np.random.default_rng(3)), np.random.default_rng(9)
    marg = Population(2, 1, dataclasses.replace(NP, replace_margin=2.0), np.random.default_rng(3))
    rng_m = np.random.default_rng(9)
    before = list(marg.individuals)
    rp = plain.replace((5, 9, 20, 3), fits, rng_p)
    rm = marg.replace((5, 9, 20, 3), fits, rng_m)
    assert rm.winners == rp.winners == (9, 20) and rm.losers == rp.losers == (5, 3)
    assert rm.children == (-1, 36) and rp.children == (36, 37)
    assert marg.individuals[5] is before[5] and marg.individuals[5].fitness == 1.0  # the draw's loser stays
    assert marg.individuals[3] is not before[3] and marg.individuals[3].id == 36 and marg.next_id == 37
    # the child born is the one the plain population put there (same draws)
    assert np.array_equal(marg.individuals[3].program.words, plain.individuals[3].program.words)
    assert marg.individuals[3].parents == (before[20].id, before[9].id)
    assert marg.tournaments == 1
    # a clear loss on both sides, and a NaN loser, are replaced
    rm2 = marg.replace((0, 1, 2, 4), [10.0, 0.0, float("nan"), 0.0], rng_m)
    assert rm2.children == (37, 38) and rm2.losers == (1, 2)
    # an exact tie never clears a margin
    rm3 = marg.replace((6, 7, 8, 10), [3.0, 3.0, 3.0, 3.0], rng_m)
    assert rm3.children == (-1, -1) and marg.next_id == 39


def test_replace_ties_use_the_rng_and_nan_loses():
    rng = np.random.default_rng(4)
    pop = Population(2, 1, NP, rng)
    first = 0
    for _ in range(400):
        res = pop.replace((0, 1, 2, 3), [1.0, 1.0, float("nan"), 0.0], rng)
        first += res.winners[0] == 0
        assert res.winners[1] == 3
    assert binomial_ok(first, 400, 0.5)


def test_replace_rejects_bad_arguments():
    rng = np.random.default_rng(5)
    pop = Population(2, 1, NP, rng)
    for idx in [(1, 1, 2, 3), (0, 1, 2, 36), (-1, 1, 2, 3)]:
        with pytest.raises(ValueError, match="distinct"):
            pop.replace(idx, [0, 0, 0, 0], rng)
    with pytest.raises(ValueError, match="4 contestants"):
        pop.replace((0, 1, 2), [0, 0, 0], rng)
    assert pop.tournaments == 0


def test_tournament_evaluates_the_four_in_order():
    rng = np.random.default_rng(6)
    pop = Population(2, 1, NP, rng)
    seen = []

    def evaluate(ind):
        seen.append(ind)
        return float(len(seen))

    check = np.random.default_rng(6)
    Population(2, 1, NP, check)
    idx = pop.select(check)  # the same draw the tournament will make
    snapshot = [pop.individuals[i] for i in idx]
    res = pop.tournament(evaluate, rng)
    assert res.indices == idx and seen == snapshot
    assert res.fitnesses == (1.0, 2.0, 3.0, 4.0) and res.winners == (idx[1], idx[3])


def _run(pop, rng, n, fitness=lambda ind: float(len(ind.program) % 7)):
    return [pop.tournament(fitness, rng) for _ in range(n)]


def _winners_and_children(pop, rng):
    """One tournament that contestants 1 and 3 win: [(winner, its child), (winner, its child)]."""
    idx = pop.select(rng)
    wins = (pop.individuals[idx[0]], pop.individuals[idx[2]])
    res = pop.replace(idx, [1, 0, 1, 0], rng)
    return [(w, pop.individuals[lo]) for w, lo in zip(wins, res.losers)]


def test_crossover_rate():
    rng = np.random.default_rng(7)
    cfg = dataclasses.replace(NP, p_crossover=0.3, p_mutation=0.0)
    pop = Population(2, 1, cfg, rng)
    n = 3000
    crossed = 0
    for _ in range(n):
        (w1, c1), (w2, c2) = _winners_and_children(pop, rng)
        # without crossover (and mutation) a child is its parent's program itself
        crossed += c1.program is not w1.program
        assert (c2.program is not w2.program) == (c1.program is not w1.program)
    assert binomial_ok(crossed, n, 0.3)


def test_default_rates_100_and_5_percent(monkeypatch):
    calls = []
    real = P.mutate

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(P, "mutate", counting)
    rng = np.random.default_rng(8)
    pop = Population(2, 1, NP, rng)
    n = 4000
    clones = 0
    for _ in range(n):
        clones += sum(c.program is w.program for w, c in _winners_and_children(pop, rng))
    assert clones == 0  # crossover 100 %: no child is a plain copy
    assert binomial_ok(len(calls), 2 * n, 0.05)  # mutation 5 % of the children


def test_mutation_rate_alone():
    rng = np.random.default_rng(9)
    cfg = dataclasses.replace(NP, p_crossover=0.0, p_mutation=0.05)
    pop = Population(2, 1, cfg, rng)
    n = 4000
    mutated = 0
    for _ in range(n):
        for w, c in _winners_and_children(pop, rng):
            child = c.program
            if child is not w.program:
                mutated += 1
                assert int(np.count_nonzero(child.words != w.program.words)) == 1
    assert binomial_ok(mutated, 2 * n, 0.05)


def test_offspring_are_valid_and_within_length():
    rng = np.random.default_rng(10)
    cfg = dataclasses.replace(NP, max_length=12, init_length=(1, 12), p_mutation=0.5,
                              n_registers=4, imm_max=100)
    pop = Population(4, 2, cfg, rng)
    x = rng.integers(-50, 50, (5, 4), dtype=np.int32)
    for _ in range(600):
        res = pop.tournament(lambda ind: float(rng.integers(0, 3)), rng)
        for i in res.losers:
            ind = pop.individuals[i]
            Program(ind.program.words)  # full validation
            assert 1 <= len(ind.program) <= 12
            for ins in ind.program:
                assert ins.rd < 4 and ins.rs < 4 and (ins.x <= 100 if ins.imm else ins.x < 4)
            assert np.array_equal(ind.fn(x), cgps.compile(ind.program, 4, 2, backend="python")(x))


def test_best():
    rng = np.random.default_rng(11)
    pop = Population(2, 1, NP, rng)
    pop.individuals[4].fitness = 3.0
    pop.individuals[7].fitness = 5.0
    pop.individuals[9].fitness = float("nan")
    assert pop.best() is pop.individuals[7]


def test_same_seed_same_run():
    def run(seed):
        rng = np.random.default_rng(seed)
        pop = Population(2, 1, NP, rng)
        _run(pop, rng, 300)
        return pop.state_dict()

    assert run(12) == run(12)
    assert run(12) != run(13)


def test_state_dict_round_trip_and_resume():
    from cgps.gp.checkpoint import rng_from_state, rng_state

    rng = np.random.default_rng(13)
    pop = Population(3, 1, NP, rng)
    _run(pop, rng, 200)
    saved = json.loads(json.dumps({"pop": pop.state_dict(), "rng": rng_state(rng)}))
    _run(pop, rng, 200)
    pop2 = Population.from_state_dict(saved["pop"])
    rng2 = rng_from_state(saved["rng"])
    assert pop2.tournaments == 200
    _run(pop2, rng2, 200)
    assert pop2.state_dict() == pop.state_dict()
    x = np.arange(12, dtype=np.int32).reshape(4, 3)
    for a, b in zip(pop, pop2):
        assert np.array_equal(a.fn(x), b.fn(x))


def test_from_state_dict_refuses_other_things():
    with pytest.raises(ValueError, match="Population"):
        Population.from_state_dict({"kind": "something"})
    rng = np.random.default_rng(14)
    d = Population(2, 1, NP, rng).state_dict()
    d["individuals"][0]["words"] = [0xFFFFFFFF]
    with pytest.raises(ValueError, match="word 0"):
        Population.from_state_dict(d)


def test_checkpoint_between_select_and_replace_resumes_exactly():
    """The on-line controller evaluates the four over time: a stop may come in between."""
    from cgps.gp.checkpoint import rng_from_state, rng_state

    rng = np.random.default_rng(15)
    pop = Population(2, 1, NP, rng)
    _run(pop, rng, 50)
    idx = pop.select(rng)
    saved = json.loads(json.dumps({"pop": pop.state_dict(), "rng": rng_state(rng)}))
    pop.replace(idx, [1.0, 2.0, 3.0, 4.0], rng)
    _run(pop, rng, 50)
    pop2 = Population.from_state_dict(saved["pop"])
    rng2 = rng_from_state(saved["rng"])
    pop2.replace(idx, [1.0, 2.0, 3.0, 4.0], rng2)
    _run(pop2, rng2, 50)
    assert pop2.state_dict() == pop.state_dict()


def test_replace_without_select_draws_for_itself():
    rng = np.random.default_rng(16)
    pop = Population(2, 1, NP, rng)
    pop.select(rng)
    res = pop.replace((3, 2, 1, 0), [0.0, 1.0, 0.0, 1.0], rng)  # not the selected four
    assert res.winners == (2, 0) and pop.tournaments == 1
    res = pop.replace((4, 5, 6, 7), [1.0, 0.0, 1.0, 0.0], rng)  # no select at all
    assert res.winners == (4, 6) and pop.tournaments == 2


def test_reseed_puts_new_random_programs_in_place():
    pop = Population(2, 1, NP, np.random.default_rng(4))
    before = list(pop.individuals)
    pop.replace(pop.select(np.random.default_rng(1)), [1.0, 2.0, 3.0, 4.0], np.random.default_rng(2))
    born = pop.tournaments
    ids = pop.reseed([3, 7], np.random.default_rng(5))
    assert ids == [38, 39] and pop.next_id == 40
    for i in (3, 7):
        ind = pop.individuals[i]
        assert ind.parents == () and ind.fitness is None and ind.born == born
        assert NP.init_length[0] <= len(ind.program) <= NP.init_length[1]
        assert not np.array_equal(ind.program.words, before[i].program.words)
        x = np.arange(10, dtype=np.int32).reshape(5, 2)
        assert np.array_equal(ind.fn(x), cgps.compile(ind.program, 2, 1, backend="python")(x))
    # the draw is the initial one's: the same generator gives the programs a new population starts with
    fresh = Population(2, 1, NP, np.random.default_rng(5))
    assert np.array_equal(pop.individuals[3].program.words, fresh.individuals[0].program.words)
    assert np.array_equal(pop.individuals[7].program.words, fresh.individuals[1].program.words)
    for bad in ([36], [-1], [2, 2]):
        with pytest.raises(ValueError, match="reseed"):
            pop.reseed(bad, np.random.default_rng(0))
