"""The hand-made FIND DARK program (cgps.robot.behaviours.HAND_FIND_DARK): what the dark task's
inputs and outputs allow, the upper bound for what evolution can find."""

from cgps.gp.population import Population
from cgps.machine.program import Program
from cgps.robot import behaviours as B
from cgps.robot.controller import ControllerConfig, OnlineController, make_env

from helpers import light_frame


frame = light_frame


def drive(fr):
    fd = B.FindDark(B.FindDarkConfig(follow_in_light=False))  # written for the plain light inputs
    fn = Population(fd.n_inputs, fd.n_outputs, programs=[Program.from_text(B.HAND_FIND_DARK)] * 36)[0].fn
    return fd.action(fn(fd.inputs(fr))).tolist()


def test_hand_find_dark_runs_in_the_light_stands_in_the_dark_and_turns_from_walls():
    assert drive(frame(95)) == [B.MAX_SPEED, B.MAX_SPEED]
    assert drive(frame(500)) == [0, 0]
    left, right = drive(frame(95, prox=(0, 0, 0, 0, 1023, 1023, 0, 0)))  # a wall on the right
    assert left < right  # it turns left, away from it
    left, right = drive(frame(95, prox=(0, 0, 1023, 1023, 0, 0, 0, 0)))  # a wall ahead
    assert left > right
    left, right = drive(frame((95, 95, 95, 400, 400, 400, 95, 95)))  # darker on the right
    assert left > right  # it turns right, toward the dark


def test_hand_find_dark_hides_on_the_default_arena():
    """Learning off, FIND DARK's population all the hand-made program, SELECT ACTION's all choosing
    it: the robot finds a dark place and stays (measured 120 s in the second window, seed 1000)."""
    env = make_env("default")
    c = OnlineController(env, "dark", ControllerConfig(learn=False, find_dark=B.FindDarkConfig(follow_in_light=False)),
                         seed=1000)
    k = [p.name for p in c.primitives].index("find_dark")
    pop = c.populations[k]
    c.populations[k] = Population(pop.n_inputs, pop.n_outputs, pop.config,
                                  programs=[Program.from_text(B.HAND_FIND_DARK)] * pop.config.size)
    sp = c.select_population
    choose = "".join(f"r{i} = r{i} ^ r{i}\n" for i in range(sp.n_outputs)) + f"r{k} = r{k} + 1\n"
    c.select_population = Population(sp.n_inputs, sp.n_outputs, sp.config,
                                     programs=[Program.from_text(choose)] * sp.config.size)
    c.run(200)
    env.close()
    assert all(p == k for p in [c.selector.choose(c.select_population[0].fn(
        c.selector.inputs(frame(a), c.last_fitness))) for a in (95, 500)])
    assert c.windows[-1].measure >= 100.0
