"""Programs exported as C99 (cgps.machine.export_c, cgps.robot.drivers.export), compiled with the
system C compiler and checked bit for bit against the reference interpreter on random inputs."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from cgps.machine import isa
from cgps.machine.backends import reference_run
from cgps.machine.export_c import instruction_c, module_c, program_c
from cgps.machine.program import Program

CC = shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="no system C compiler (cc)")

#: Inputs that find the edges of 32-bit arithmetic, besides random ones.
EDGES = (0, 1, -1, 2, 31, 32, 33, 8191, -8192, 2 ** 31 - 1, -(2 ** 31), 2 ** 16, -(2 ** 16) + 1)


def build(tmp_path, source: str, main: str, name: str = "prog") -> str:
    c = tmp_path / f"{name}.c"
    c.write_text(source + "\n#include <stdio.h>\n#include <inttypes.h>\n" + main)
    exe = tmp_path / name
    r = subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", str(c), "-o", str(exe)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[:3000]
    return str(exe)


def run_exe(exe: str, rows) -> list[list[int]]:
    text = "".join(" ".join(str(int(v)) for v in r) + "\n" for r in rows)
    out = subprocess.run([exe], input=text, check=True, capture_output=True, text=True).stdout
    return [[int(v) for v in line.split()] for line in out.splitlines()]


def cases(rng, n, k):
    x = rng.integers(-(2 ** 31), 2 ** 31, size=(n, k), dtype=np.int64)
    x[: len(EDGES)] = np.array(EDGES)[:, None][: min(n, len(EDGES))]
    x[len(EDGES): 2 * len(EDGES)] = rng.integers(-40, 40, size=(len(EDGES), k))
    return x


def test_each_operator_as_c():
    assert instruction_c(isa.Instruction(isa.MUL, 1, 2, True, 817)) == "r1 = (uint32_t)(1u * r2 * 817u);"
    assert instruction_c(isa.Instruction(isa.SHL, 0, 0, False, 5)) == "r0 = (uint32_t)(r0 << (r5 & 31u));"
    assert instruction_c(isa.Instruction(isa.SHR, 3, 4, True, 4620)) == "r3 = (uint32_t)(r4 >> 12u);"
    assert instruction_c(isa.Instruction(isa.SUB, 7, 6, False, 6)) == "r7 = (uint32_t)(r6 - r6);"
    with pytest.raises(ValueError):
        program_c(Program.from_text("r0 = r0 + 1"), 1, 1, "not a name")


@pytest.mark.parametrize("effective", [True, False])
def test_random_programs_agree_with_the_reference_bit_for_bit(tmp_path, effective):
    rng = np.random.default_rng(14 + effective)
    shapes = [(int(rng.integers(1, 9)), int(rng.integers(1, 9))) for _ in range(40)]
    progs = [Program.random(rng, length=(1, 64)) for _ in shapes]
    progs.append(Program.from_text("r0 = r0 << r1\nr1 = r1 >> r0\nr2 = r2 * r2"))  # counts >= 32 masked
    shapes.append((3, 3))
    funcs = [program_c(p, k, m, f"p{i}", comment=f"program {i}", effective=effective)
             for i, (p, (k, m)) in enumerate(zip(progs, shapes))]
    dispatch = "\n".join(
        f"        case {i}: {{ int32_t in[{k}], out[{m}]; for (j = 0; j < {k}; j++) in[j] = (int32_t)v[j];"
        f" p{i}(in, out); for (j = 0; j < {m}; j++) printf(\"%\" PRId32 \" \", out[j]); break; }}"
        for i, (k, m) in enumerate(shapes))
    main = f"""
int main(void)
{{
    long long p, v[8];
    int j;
    while (scanf("%lld", &p) == 1) {{
        for (j = 0; j < 8; j++) if (scanf("%lld", &v[j]) != 1) return 1;
        switch ((int)p) {{
{dispatch}
        default: return 2;
        }}
        printf("\\n");
    }}
    return 0;
}}
"""
    exe = build(tmp_path, module_c(funcs, header="test"), main)
    rows, want = [], []
    for i, (p, (k, m)) in enumerate(zip(progs, shapes)):
        x = cases(rng, 64, 8)
        rows += [[i] + list(r) for r in x]
        want += reference_run(p.words, k, m, x[:, :k].tolist())
    got = run_exe(exe, rows)
    assert got == want


@pytest.fixture(scope="module")
def controller_state():
    from cgps.robot.behaviours import DEFAULT_PRIMITIVES
    from cgps.robot.controller import ControllerConfig, OnlineController, make_env

    env = make_env("default")
    c = OnlineController(env, "dark", ControllerConfig(primitives=DEFAULT_PRIMITIVES), seed=5)
    c.run(25)
    state = c.state_dict()
    env.close()
    return state


def random_frames(rng, n):
    f = np.zeros((n, 20), dtype=np.int64)
    f[:, :16] = rng.integers(0, 1024, size=(n, 16))
    f[: n // 4, 8:16] = rng.choice([0, 1023, 1000, 7], size=(n // 4, 8))
    f[:, 16:18] = rng.integers(-20, 21, size=(n, 2))
    f[n // 4: n // 2, 16:18] = 0  # stalled wheels (GO AHEAD reads them)
    f[:, 18:20] = rng.integers(-(2 ** 31), 2 ** 31, size=(n, 2))
    return f


@pytest.mark.parametrize("population, stall_as", [("go_ahead", "touching"), ("go_ahead", "turn"),
                                                   ("go_ahead", "turn steer"), ("go_ahead", "touching steer"),
                                                   ("go_ahead", "turn inner"), ("go_ahead", "unsaid"),
                                                   ("avoid_obstacle", None), ("seek_obstacle", None),
                                                   ("seek_obstacle", "unsaid"), ("find_dark", None),
                                                   ("find_dark", "follow"), ("find_dark", "plain"),
                                                   ("find_dark", "follow even")])
def test_the_controllers_mapping_and_programs_agree_with_python(tmp_path, controller_state, population, stall_as):
    import copy

    from cgps.robot.behaviours import GoAheadConfig, get_primitive
    from cgps.robot.drivers.export import controller_c

    state = controller_state
    prim = get_primitive(population)
    if stall_as == "unsaid":  # a state that predates the primitive's settings: the defaults, as on loading
        state = copy.deepcopy(state)
        for key in ("stall_as", "sides", "feel_stall", "mode", "follow_shift", "follow_front"):
            state["config"].get(population, {}).pop(key, None)
    elif population == "find_dark" and stall_as is not None:  # FindDarkConfig.follow_in_light on and off
        from cgps.robot.behaviours import FindDarkConfig

        state = copy.deepcopy(state)
        follow, even = stall_as.startswith("follow"), stall_as.endswith("even")  # and follow_even
        state["config"].setdefault("find_dark", {}).update(follow_in_light=follow, follow_even=even)
        prim = get_primitive(population, FindDarkConfig(follow_in_light=follow, follow_even=even))
    elif stall_as is not None:  # GO AHEAD's two readings of a stall (behaviours.GoAheadConfig.stall_as)
        state = copy.deepcopy(state)
        stall_as, _, sides = stall_as.partition(" ")  # and its two side readings (GoAheadConfig.sides)
        sides = sides or "crossed"
        state["config"].setdefault("go_ahead", {}).update(stall_as=stall_as, sides=sides)
        prim = get_primitive(population, GoAheadConfig(stall_as=stall_as, sides=sides))
    names = list(state["config"]["primitives"])
    pop = state["populations"][names.index(population)]
    k = prim.n_inputs
    src = controller_c(state, population)
    main = f"""
int main(void)
{{
    long long v[20];
    int32_t frame[20], in[{k}], out[2], speeds[2];
    int j, i;
    for (;;) {{
        for (j = 0; j < 20; j++) {{ if (scanf("%lld", &v[j]) != 1) return 0; frame[j] = (int32_t)v[j]; }}
        {population}_inputs(frame, in);
        for (j = 0; j < {k}; j++) printf("%" PRId32 " ", in[j]);
        {population}_step(frame, speeds);
        printf("%" PRId32 " %" PRId32 " ", speeds[0], speeds[1]);
        for (i = 0; i < {population.upper()}_COUNT; i++) {{
            {population}_program(i, in, out);
            printf("%" PRId32 " %" PRId32 " ", out[0], out[1]);
        }}
        printf("\\n");
    }}
}}
"""
    exe = build(tmp_path, src, main, population)
    frames = random_frames(np.random.default_rng(3), 300)
    got = run_exe(exe, frames)
    fits = [e["fitness"] for e in pop["individuals"]]
    best = max((i for i, f in enumerate(fits) if f is not None), key=lambda i: fits[i], default=0)
    for frame, row in zip(frames, got):
        x = prim.inputs(frame.astype(np.int32)).tolist()
        outs = [reference_run(e["words"], k, 2, [x])[0] for e in pop["individuals"]]
        speeds = prim.action(np.array(outs[best], dtype=np.int32)).astype(int).tolist()
        assert row == x + speeds + [v for o in outs for v in o]


def test_select_action_exports_its_programs_and_choice(tmp_path, controller_state):
    from cgps.robot.drivers.export import controller_c

    src = controller_c(controller_state, "select_action")
    last = len(controller_state["select_population"]["individuals"]) - 1
    assert "int cgps_choose(" in src and f"void select_action_{last}(" in src
    assert f"void select_action_{last + 1}(" not in src
    build(tmp_path, src, "int main(void) { int32_t o[4] = {1, 5, 5, 2}; return cgps_choose(o) == 1 ? 0 : 1; }\n")


def test_cgps_export_writes_c_that_compiles(tmp_path, controller_state, capsys):
    from cgps.cli.main import main
    from cgps.gp.checkpoint import save_checkpoint

    ck = tmp_path / "run.ckpt"
    save_checkpoint(ck, {"kind": "cgps-run", "arena": "default", "controller": controller_state})
    out = tmp_path / "out.c"
    assert main(["export", str(ck), "--population", "avoid_obstacle", "--c", str(out)]) == 0
    subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-c", str(out),
                    "-o", str(tmp_path / "out.o")], check=True)
    assert main(["export", str(ck), "--population", "nope", "--c", str(out)]) == 2
    assert "no population 'nope' here; there are: go_ahead, avoid_obstacle" in capsys.readouterr().err
    (tmp_path / "bad").write_text("not a checkpoint")
    assert main(["export", str(tmp_path / "bad"), "--population", "go_ahead", "--c", str(out)]) == 2
