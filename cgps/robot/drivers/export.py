"""An evolved population as a C99 controller for the robot's own processor.

``controller_c(state, population)`` turns the on-line controller's state (a
``cgps run`` checkpoint's "controller") into one C file: a function per
program of the population (cgps.machine.export_c), and, for an action
primitive, the controller's mapping around them, the same arithmetic as
cgps.robot.behaviours:

- ``NAME_inputs(frame, in)``: the 20-int sensor frame (ambient 0-7,
  proximity 8-15, speed left and right, position counters) to the
  primitive's input registers;
- ``cgps_motor_speeds(out, speeds)``: the output registers r0, r1 to the two
  wheel speeds (each >> OUTPUT_SHIFT, an arithmetic shift, clipped to
  +-MAX_SPEED), the D command's arguments;
- ``NAME_step(frame, speeds)``: one decision with the best program (by last
  fitness), ``NAME_program(i, ...)`` any of them by index.

SELECT ACTION's programs are exported with ``cgps_choose`` (the largest
output wins, ties to the first); its fitness inputs come from the host's
evaluations, so it has no step function.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ... import common
from ...machine.export_c import c_identifier, module_c, program_c
from ...machine.program import Program
from ..behaviours import (AMB_DARK, FIND_DARK_FOLLOW, FOLLOW_CLIP, FREE_BY_LIGHT, FREE_HALF, LIGHT_SHIFT, FREE_SHIFT,
                          MAX_SPEED, OUTPUT_SHIFT, PROX, PROX_MAX, SPEED_L, SPEED_R, FindDarkConfig, GoAheadConfig,
                          SeekObstacleConfig, get_primitive)

_P = PROX.start

# Helpers of the mapping: Python's >> on a negative int rounds down, C's is
# implementation-defined, so the mapping shifts through cgps_asr.
_ASR_C = """\
/* v >> s rounded down (Python's >>), defined for negative v too. */
static int32_t cgps_asr(int32_t v, unsigned s)
{
    return v >= 0 ? (int32_t)(v >> s) : (int32_t)(-1 - ((-1 - v) >> s));
}
"""

_MAX3_C = """\
static int32_t cgps_max3(int32_t a, int32_t b, int32_t c)
{
    int32_t m = a > b ? a : b;
    return m > c ? m : c;
}
"""

_FREE_C = f"""\
/* Free space over some proximity sensors: ((1023 - the largest) >> {FREE_SHIFT}) - {FREE_HALF}. */
static int32_t cgps_free(int32_t nearest)
{{
    return cgps_asr({PROX_MAX} - nearest, {FREE_SHIFT}u) - {FREE_HALF};
}}
"""

_LIGHT_C = f"""\
/* The light over three ambient sensors: (3 * {AMB_DARK} - their sum) >> {LIGHT_SHIFT}, at least 0. */
static int32_t cgps_light(int32_t v)
{{
    return v > 0 ? (int32_t)(v >> {LIGHT_SHIFT}u) : 0;
}}
"""

_SPEEDS_C = f"""\
/* The output registers r0 (left), r1 (right) as wheel speeds: >> {OUTPUT_SHIFT}, clipped to +-{MAX_SPEED}. */
void cgps_motor_speeds(const int32_t out[2], int32_t speeds[2])
{{
    int k;
    for (k = 0; k < 2; k++) {{
        int32_t v = cgps_asr(out[k], {OUTPUT_SHIFT}u);
        speeds[k] = v < -{MAX_SPEED} ? -{MAX_SPEED} : (v > {MAX_SPEED} ? {MAX_SPEED} : v);
    }}
}}
"""


_FOLLOW_C = f"""\
/* behaviours.follow_error: the nearer side's reading (0-1 or 4-5) from target plus front_weight x the
   front (2-3), signed to steer away from a wall too near; 0 where none reads more than floor; clipped,
   >> shift. */
static int32_t cgps_follow(const int32_t frame[20], int32_t target, int32_t front_weight, unsigned shift,
                           int32_t floor)
{{
    int32_t l = frame[{_P}] > frame[{_P + 1}] ? frame[{_P}] : frame[{_P + 1}];
    int32_t r = frame[{_P + 4}] > frame[{_P + 5}] ? frame[{_P + 4}] : frame[{_P + 5}];
    int32_t f = frame[{_P + 2}] > frame[{_P + 3}] ? frame[{_P + 2}] : frame[{_P + 3}];
    int32_t e;
    if (l <= floor && r <= floor && f <= floor)
        return 0;
    e = l >= r ? l - target + front_weight * f : target - r - front_weight * f;
    e = e > {FOLLOW_CLIP} ? {FOLLOW_CLIP} : (e < -{FOLLOW_CLIP} ? -{FOLLOW_CLIP} : e);
    return cgps_asr(e, shift);
}}
"""


def _seek_follow(cfg: SeekObstacleConfig) -> tuple[str, ...]:
    """SEEK OBSTACLE's "follow" inputs in C, with the state's numbers (behaviours.SeekObstacle)."""
    t, w, b, sh, fl = (int(getattr(cfg, k))
                       for k in ("follow_target", "follow_front", "follow_base", "follow_shift", "follow_floor"))
    e = f"cgps_follow(frame, {t}, {w}, {sh}u, {fl})"
    return (f"{b} + {e}", f"{b} - {e}", _FREE["front"], _FREE["rear"])


def _mapping_prelude(exprs) -> str:
    """The helpers the mapping uses (only those: an unused static function is a warning)."""
    text = " ".join(exprs)
    parts = [_ASR_C]
    if "cgps_max3" in text:
        parts.append(_MAX3_C)
    if "cgps_free" in text:
        parts.append(_FREE_C)
    if "cgps_light" in text:
        parts.append(_LIGHT_C)
    if "cgps_follow" in text:
        parts.append(_FOLLOW_C)
    parts.append(_SPEEDS_C)
    return "\n".join(parts)


_FREE = {
    "left": f"cgps_free(cgps_max3(frame[{_P}], frame[{_P + 1}], frame[{_P + 2}]))",
    "right": f"cgps_free(cgps_max3(frame[{_P + 3}], frame[{_P + 4}], frame[{_P + 5}]))",
    "front": f"cgps_free(frame[{_P + 2}] > frame[{_P + 3}] ? frame[{_P + 2}] : frame[{_P + 3}])",
    "rear": f"cgps_free(frame[{_P + 6}] > frame[{_P + 7}] ? frame[{_P + 6}] : frame[{_P + 7}])",
}

_LIGHT = {side: f"cgps_light({3 * AMB_DARK} - (frame[{i}] + frame[{i + 1}] + frame[{i + 2}]))"
          for side, i in (("left", 0), ("right", 3))}

#: behaviours.GoAhead: both wheels stand still (behaviours.stalled) and the rear is clear.
_STALLED_REAR_CLEAR = f"(frame[{SPEED_L}] == 0 && frame[{SPEED_R}] == 0 && {_FREE['rear']} > 0)"


def _felt(expr: str) -> str:
    """GO AHEAD's free space as the robot feels it: touching while stalled with the rear clear."""
    return f"({_STALLED_REAR_CLEAR} ? -{FREE_HALF} : {expr})"


#: behaviours.stalled: both wheels stand still.
_STALLED = f"(frame[{SPEED_L}] == 0 && frame[{SPEED_R}] == 0)"


def go_ahead_c(ga: GoAheadConfig) -> tuple[str, ...]:
    """GO AHEAD's inputs in C for its settings ``ga`` (behaviours.GoAhead.inputs): the free spaces as
    ``sides`` makes them ("crossed": right, left, front; "steer": front +- (right - left) / 2;
    "inner": front + min(0, right - left), front - max(0, right - left)), then, with
    ``feel_stall``, the stall's reading (``stall_as`` "turn": right clear, left and front touching;
    "touching": all three touching while the rear is clear)."""
    sides = ga.sides
    right, left, f = _FREE["right"], _FREE["left"], _FREE["front"]
    diff = f"({right} - {left})"
    if sides == "crossed":
        plain = (right, left, f)
    elif sides == "steer":
        half = f"cgps_asr({right} - {left}, 1)"
        plain = (f"{f} + {half}", f"{f} - {half}", f)
    elif sides == "inner":
        plain = (f"{f} + ({diff} < 0 ? {diff} : 0)", f"{f} - ({diff} > 0 ? {diff} : 0)", f)
    else:
        raise ValueError(f"no C mapping of go_ahead.sides={sides!r}")
    if not ga.feel_stall:
        return plain
    if ga.stall_as == "turn":
        return tuple(f"({_STALLED} ? {v} : {x})" for v, x in zip((FREE_HALF - 1, -FREE_HALF, -FREE_HALF), plain))
    return tuple(_felt(x) for x in plain)


def find_dark_c(fd: FindDarkConfig) -> tuple[str, ...] | None:
    """FIND DARK's inputs in C for its settings ``fd`` (behaviours.FindDark.inputs): the light on
    each side, with ``follow_in_light`` plus and minus the wall-follow error (SEEK's default
    numbers, behaviours.FIND_DARK_FOLLOW) times the summed light >> FREE_BY_LIGHT (with
    ``follow_even`` added to both sides' mean light); their plain
    difference; the crossed free space.  None with ``free_by_light`` (no C mapping of it)."""
    if fd.free_by_light:
        return None
    left, right = _LIGHT["left"], _LIGHT["right"]
    diff = f"{left} - {right}"
    if fd.follow_in_light:
        f = FIND_DARK_FOLLOW
        e = (f"cgps_asr(cgps_follow(frame, {int(f.follow_target)}, {int(f.follow_front)}, {int(f.follow_shift)}u, "
             f"{int(f.follow_floor)}) * ({left} + {right}), {FREE_BY_LIGHT}u)")
        if fd.follow_even:
            left = right = f"cgps_asr({left} + {right}, 1u)"
        left, right = f"{left} + {e}", f"{right} - {e}"
    return (left, right, diff, _FREE["right"], _FREE["left"], _FREE["front"])


#: The input mapping of each built-in primitive, in C (one expression per input register).
INPUTS_C: dict[str, tuple[str, ...]] = {
    "go_ahead": go_ahead_c(GoAheadConfig()),  # the defaults' reading; controller_c uses the state's
    "avoid_obstacle": (_FREE["right"], _FREE["left"], _FREE["front"], _FREE["rear"],
                       f"frame[{SPEED_L}] + frame[{SPEED_R}]"),
    "seek_obstacle": (_FREE["left"], _FREE["right"], _FREE["front"], _FREE["rear"]),
    "find_dark": find_dark_c(FindDarkConfig()),  # the defaults' reading; controller_c uses the state's
}

SELECT_ACTION = "select_action"


def population_names(state: dict[str, Any]) -> list[str]:
    """The populations a controller state holds: its primitives, then select_action."""
    return list(state["config"]["primitives"]) + [SELECT_ACTION]


def _settings(state: dict[str, Any], cls: type, population: str):
    """A primitive's settings in a controller state, read as loading reads them
    (ControllerConfig.from_dict): a setting the state lacks is the default."""
    return common.from_dict(cls, state["config"].get(population, {}), prefix=f"{population}.")


def controller_c(state: dict[str, Any], population: str, source: str = "") -> str:
    """The C99 file for one population of a controller state (OnlineController.state_dict())."""
    names = population_names(state)
    if population not in names:
        raise ValueError(f"no population {population!r} here; there are: {', '.join(names)}")
    if population == SELECT_ACTION:
        pop = state["select_population"]
    else:
        pop = state["populations"][names.index(population)]
    k, m = int(pop["n_inputs"]), int(pop["n_outputs"])
    inds = pop["individuals"]
    ident = c_identifier(population)
    fits = [e["fitness"] for e in inds]
    scored = [i for i, f in enumerate(fits) if f is not None and f == f]
    best = max(scored, key=lambda i: fits[i]) if scored else 0  # the first of the best, as Population.best
    functions = []
    for i, e in enumerate(inds):
        prog = Program(np.asarray(e["words"], dtype=np.int64))
        n_eff = len(prog.effective_words(m))
        functions.append(program_c(prog, k, m, f"{ident}_{i}",
                                   comment=f"{population} #{i} (id {e['id']}, last fitness {e['fitness']}): "
                                           f"{len(prog)} instructions, {n_eff} of them reach an output"))
    table = [f"typedef void (*{ident}_fn)(const int32_t in[{k}], int32_t out[{m}]);",
             f"#define {ident.upper()}_COUNT {len(inds)}",
             f"#define {ident.upper()}_BEST {best}",
             f"static const {ident}_fn {ident}_programs[{len(inds)}] = {{"
             + ", ".join(f"{ident}_{i}" for i in range(len(inds))) + "};",
             "",
             f"/* Program i of the population (0..{len(inds) - 1}) on one case. */",
             f"void {ident}_program(int i, const int32_t in[{k}], int32_t out[{m}])",
             "{", f"    {ident}_programs[i](in, out);", "}", ""]
    extra = "\n".join(table)
    if population == SELECT_ACTION:
        extra += "\n" + _choose_c(m)
    else:
        exprs = INPUTS_C.get(population)
        seek = None
        if population == "go_ahead":
            exprs = go_ahead_c(_settings(state, GoAheadConfig, population))
        if population == "find_dark":
            exprs = find_dark_c(_settings(state, FindDarkConfig, population))
        if population == "seek_obstacle":
            seek = _settings(state, SeekObstacleConfig, population)
            if seek.mode == "follow":
                exprs = _seek_follow(seek)
            elif seek.mode != "front":
                exprs = None  # no C mapping of the "side" mode (behaviours.SeekObstacleConfig.mode)
        prim = get_primitive(population, seek)
        if exprs is None or len(exprs) != prim.n_inputs:
            extra += f"\n/* {population}: no C input mapping is known; call {ident}_program yourself. */\n"
        else:
            extra += "\n" + _mapping_prelude(exprs) + "\n" + _inputs_c(ident, population, prim, exprs) + "\n" \
                + _step_c(ident, k)
    header = (f"{population}: {len(inds)} evolved programs, exported by cgps (C99).\n"
              + (f"From {source}.\n" if source else "")
              + "Registers are uint32_t; ADD, SUB, MUL wrap modulo 2^32; shift counts are masked with 31.\n"
              + "The frame: ambient[0..7] (O), proximity[0..7] (N), speed left, right (E),\n"
              + "position counters left, right (H), as the K-Team protocol gives them.")
    return module_c(functions, header=header, extra=extra)


def _inputs_c(ident: str, population: str, prim, exprs) -> str:
    lines = [f"/* {population}'s input registers from the sensor frame: "
             + ", ".join(prim.input_names) + ". */",
             f"void {ident}_inputs(const int32_t frame[20], int32_t in[{len(exprs)}])", "{"]
    lines += [f"    in[{i}] = {e};" for i, e in enumerate(exprs)]
    lines.append("}")
    return "\n".join(lines) + "\n"


def _step_c(ident: str, k: int) -> str:
    return (f"/* One decision: the best program ({ident.upper()}_BEST) from the frame to the wheel speeds. */\n"
            f"void {ident}_step(const int32_t frame[20], int32_t speeds[2])\n"
            "{\n"
            f"    int32_t in[{k}], out[2];\n"
            f"    {ident}_inputs(frame, in);\n"
            f"    {ident}_programs[{ident.upper()}_BEST](in, out);\n"
            "    cgps_motor_speeds(out, speeds);\n"
            "}\n")


def _choose_c(m: int) -> str:
    return ("/* SELECT ACTION's choice: the index of the largest output (ties: the first). */\n"
            f"int cgps_choose(const int32_t out[{m}])\n"
            "{\n"
            "    int k, best = 0;\n"
            f"    for (k = 1; k < {m}; k++)\n"
            "        if (out[k] > out[best])\n"
            "            best = k;\n"
            "    return best;\n"
            "}\n")
