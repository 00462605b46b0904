"""A `Program` as dependency-free C99: one ``.h``/``.c`` pair, ``float`` only, no heap, weights ``static const``.

The interface (`HEADER`, `SOURCE`)::

    typedef struct { float s[FLUIDROLL_POLICY_STATE_SIZE]; } fluidroll_policy_state;
    void  fluidroll_policy_reset(fluidroll_policy_state *state);   /* at every episode's start */
    float fluidroll_policy_step(fluidroll_policy_state *state, const float obs[FLUIDROLL_POLICY_OBS_SIZE]);

``step`` returns the action in [-1, 1] (the command, see manifest.json) and updates the state; it
uses two scratch vectors on the stack and nothing beyond ``<math.h>`` (tanhf, expf, atan2f, floorf,
fabsf, fminf, fmaxf). Beside the pair, `c_sources` writes two small programs for a host computer:
``fluidroll_policy_main.c``, the policy process of the hardware-in-the-loop harness (the line
protocol of `fluidroll_env.deploy.hil`), and ``fluidroll_policy_bench.c``, which times the step.
"""

from __future__ import annotations

import numpy as np

from ...physics.observation import GAMMA_DOT_SCALE, ROD_VELOCITY_SCALE, THETA_DOT_SCALE
from .program import LSTM, Activation, Affine, Clip, Dense, ExportError, Normalize, PDLaw, Program, Residual, Stack

__all__ = ["HEADER", "SOURCE", "MAIN", "BENCH", "c_sources", "c_float"]

HEADER = "fluidroll_policy.h"
SOURCE = "fluidroll_policy.c"
MAIN = "fluidroll_policy_main.c"
BENCH = "fluidroll_policy_bench.c"


def c_float(value: float) -> str:
    """A float32 as a C literal that reads back to the same float (``%.9g``, with ``f``)."""
    v = float(np.float32(value))
    if not np.isfinite(v):
        raise ExportError(f"non-finite constant {value!r} in the policy")
    text = f"{v:.9g}"
    if not any(ch in text for ch in ".en"):
        text += ".0"
    return text + "f"


def _array(name: str, a: np.ndarray) -> str:
    a = np.asarray(a, dtype=np.float32)
    if a.ndim == 1:
        body = _rows(a)
        return f"static const float {name}[{a.shape[0]}] = {{\n{body}\n}};\n"
    rows = ",\n".join("  {" + _rows(row, indent="").strip() + "}" for row in a)
    return f"static const float {name}[{a.shape[0]}][{a.shape[1]}] = {{\n{rows}\n}};\n"


def _rows(a: np.ndarray, indent: str = "  ", per_line: int = 8) -> str:
    items = [c_float(v) for v in np.asarray(a).ravel()]
    return ",\n".join(indent + ", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line))


def _activation(op: Activation, n: int) -> str:
    expr = {"tanh": "tanhf(x[i])", "relu": "(x[i] > 0.0f ? x[i] : 0.0f)",
            "sigmoid": "1.0f / (1.0f + expf(-x[i]))", "silu": "x[i] / (1.0f + expf(-x[i]))",
            "elu": f"(x[i] > 0.0f ? x[i] : {c_float(op.alpha)} * (expf(x[i]) - 1.0f))",
            "leaky_relu": f"(x[i] > 0.0f ? x[i] : {c_float(op.alpha)} * x[i])"}.get(op.kind)
    if expr is None:
        raise ExportError(f"activation {op.kind!r} has no C export")
    return f"    for (int i = 0; i < {n}; ++i) x[i] = {expr};\n"


def _pd(op: PDLaw, out: str = "x[0]") -> str:
    """The law on the observation in ``x``, its command written to ``out``."""
    o = op.offset
    lines = ["    {\n"]
    if op.source == "state":
        lines.append("        float phi = atan2f(x[0], x[1]);\n"
                     f"        float phi_dot = {c_float(THETA_DOT_SCALE)} * x[2] + "
                     f"{c_float(GAMMA_DOT_SCALE)} * x[3];\n")
        rod = "x[5]"
    else:
        lines.append("        float tilt = atan2f(x[1], x[2]);\n"
                     "        float hall = atan2f(x[3], x[4]);\n"
                     "        float phi = fluidroll_wrap(tilt + hall);\n"
                     "        float rate = 0.0f;\n"
                     f"        if (state->s[{o}] > 0.5f) rate = fluidroll_wrap(hall - state->s[{o + 1}]) / "
                     f"{c_float(op.dt)};\n"
                     f"        state->s[{o}] = 1.0f;\n"
                     f"        state->s[{o + 1}] = hall;\n"
                     f"        float phi_dot = {c_float(THETA_DOT_SCALE)} * x[0] + rate;\n")
        rod = "x[6]"
    lines.append(f"        float torque = {c_float(op.kp)} * (phi - ({c_float(op.target)})) + "
                 f"{c_float(op.kd)} * phi_dot;\n")
    if op.motor is None:
        lines.append(f"        {out} = fminf(fmaxf(torque / {c_float(op.max_torque)}, -1.0f), 1.0f);\n")
    else:
        stall, no_load = op.motor
        lines.append(f"        float speed = 6.28318531f * fabsf({rod} * {c_float(ROD_VELOCITY_SCALE)}) / "
                     f"{c_float(op.screw_lead)};\n"
                     f"        float voltage = fminf(fabsf(torque) / {c_float(stall)} + speed / "
                     f"{c_float(no_load)}, 1.0f);\n"
                     f"        {out} = torque < 0.0f ? -voltage : voltage;\n")
    lines.append("    }\n")
    return "".join(lines)


def _source(program: Program, header_comment: str) -> str:
    widths = program.widths()
    width = program.scratch_width()
    consts, body = [], []
    uses_wrap = uses_base = False
    for k, (op, n_in, n_out) in enumerate(zip(program.ops, widths, widths[1:])):
        if isinstance(op, Normalize):
            consts += [_array(f"NORM{k}_MEAN", op.mean), _array(f"NORM{k}_STD", op.std)]
            clip = c_float(op.clip)
            body.append(f"    /* {k}: observation normalisation (VecNormalize) */\n"
                        f"    for (int i = 0; i < {n_in}; ++i) x[i] = fminf(fmaxf((x[i] - NORM{k}_MEAN[i]) / "
                        f"NORM{k}_STD[i], -{clip}), {clip});\n")
        elif isinstance(op, Stack):
            o, n, size = op.offset, op.n, op.n * op.k
            body.append(f"    /* {k}: frame stack of {op.k} observations, oldest first */\n"
                        f"    for (int i = 0; i < {size - n}; ++i) state->s[{o} + i] = state->s[{o + n} + i];\n"
                        f"    for (int i = 0; i < {n}; ++i) state->s[{o + size - n} + i] = x[i];\n"
                        f"    for (int i = 0; i < {size}; ++i) x[i] = state->s[{o} + i];\n")
        elif isinstance(op, Dense):
            consts += [_array(f"W{k}", op.weight), _array(f"B{k}", op.bias)]
            body.append(f"    /* {k}: linear {n_in} -> {n_out} */\n"
                        f"    for (int i = 0; i < {n_out}; ++i) {{\n"
                        f"        float acc = B{k}[i];\n"
                        f"        for (int j = 0; j < {n_in}; ++j) acc += W{k}[i][j] * x[j];\n"
                        "        y[i] = acc;\n    }\n"
                        "    t = x; x = y; y = t;\n")
        elif isinstance(op, Activation):
            body.append(f"    /* {k}: {op.kind} */\n" + _activation(op, n_out))
        elif isinstance(op, LSTM):
            h, o = op.hidden, op.offset
            consts += [_array(f"LSTM{k}_WIH", op.w_ih), _array(f"LSTM{k}_WHH", op.w_hh), _array(f"LSTM{k}_B", op.bias)]
            body.append(
                f"    /* {k}: LSTM layer, {n_in} inputs, {h} hidden; state h at {o}, c at {o + h} */\n"
                f"    for (int i = 0; i < {h}; ++i) {{\n"
                f"        float g[4];\n"
                f"        for (int q = 0; q < 4; ++q) {{\n"
                f"            int r = q * {h} + i;\n"
                f"            float acc = LSTM{k}_B[r];\n"
                f"            for (int j = 0; j < {n_in}; ++j) acc += LSTM{k}_WIH[r][j] * x[j];\n"
                f"            for (int j = 0; j < {h}; ++j) acc += LSTM{k}_WHH[r][j] * state->s[{o} + j];\n"
                f"            g[q] = acc;\n"
                f"        }}\n"
                f"        float c = 1.0f / (1.0f + expf(-g[1])) * state->s[{o + h} + i] + "
                f"1.0f / (1.0f + expf(-g[0])) * tanhf(g[2]);\n"
                f"        y[i] = 1.0f / (1.0f + expf(-g[3])) * tanhf(c);\n"
                f"        y[{h} + i] = c;  /* the new c, kept until every gate has read the old h */\n"
                f"    }}\n"
                f"    for (int i = 0; i < {2 * h}; ++i) state->s[{o} + i] = y[i];\n"
                "    t = x; x = y; y = t;\n")
        elif isinstance(op, Clip):
            consts += [_array(f"CLIP{k}_LOW", op.low), _array(f"CLIP{k}_HIGH", op.high)]
            body.append(f"    /* {k}: clip */\n"
                        f"    for (int i = 0; i < {n_out}; ++i) x[i] = fminf(fmaxf(x[i], CLIP{k}_LOW[i]), "
                        f"CLIP{k}_HIGH[i]);\n")
        elif isinstance(op, Affine):
            consts += [_array(f"AFF{k}_SCALE", op.scale), _array(f"AFF{k}_SHIFT", op.shift)]
            body.append(f"    /* {k}: scale */\n"
                        f"    for (int i = 0; i < {n_out}; ++i) x[i] = x[i] * AFF{k}_SCALE[i] + AFF{k}_SHIFT[i];\n")
        elif isinstance(op, PDLaw):
            uses_wrap = uses_wrap or op.source == "raw"
            if op.append:
                uses_base = True
                body.append(f"    /* {k}: the pd law on the {op.source} observation, its command appended */\n"
                            + _pd(op, "base") + f"    x[{n_in}] = base;\n")
            else:
                body.append(f"    /* {k}: the pd law on the {op.source} observation */\n" + _pd(op))
        elif isinstance(op, Residual):
            uses_base = True
            body.append(f"    /* {k}: the residual policy's command, clip(base + scale * clip(x, -1, 1), -1, 1) */\n"
                        f"    x[0] = fminf(fmaxf(base + {c_float(op.scale)} * fminf(fmaxf(x[0], -1.0f), 1.0f), "
                        "-1.0f), 1.0f);\n")
        else:
            raise ExportError(f"op {type(op).__name__} has no C export")
    wrap = ("static float fluidroll_wrap(float a)\n{\n"
            "    return a - 6.28318531f * floorf((a + 3.14159265f) / 6.28318531f);\n}\n\n") if uses_wrap else ""
    return (f"/* {header_comment} */\n#include <math.h>\n\n#include \"{HEADER}\"\n\n" + "\n".join(consts) + "\n"
            + wrap
            + "void fluidroll_policy_reset(fluidroll_policy_state *state)\n{\n"
            "    for (int i = 0; i < FLUIDROLL_POLICY_STATE_SIZE; ++i) state->s[i] = 0.0f;\n}\n\n"
            "float fluidroll_policy_step(fluidroll_policy_state *state, const float obs[FLUIDROLL_POLICY_OBS_SIZE])\n"
            f"{{\n    float a[{width}], b[{width}];\n    float *x = a, *y = b, *t;\n"
            "    (void)state; (void)y; (void)t;\n"
            + ("    float base = 0.0f;  /* the classical command of this step */\n    (void)base;\n"
               if uses_base else "")
            +             f"    for (int i = 0; i < {program.obs_size}; ++i) x[i] = obs[i];\n"
            + "".join(body) + "    return x[0];\n}\n")


def _header(program: Program, comment: str, dt: float) -> str:
    return (f"/* {comment} */\n#ifndef FLUIDROLL_POLICY_H\n#define FLUIDROLL_POLICY_H\n\n"
            f"#define FLUIDROLL_POLICY_OBS_SIZE {program.obs_size}\n"
            f"#define FLUIDROLL_POLICY_STATE_SIZE {max(program.state_size, 1)}  /* floats; at least 1 */\n"
            f"#define FLUIDROLL_POLICY_CONTROL_PERIOD_S {c_float(dt)}\n\n"
            "typedef struct {\n    float s[FLUIDROLL_POLICY_STATE_SIZE];\n} fluidroll_policy_state;\n\n"
            "/* Zero the state: call at every episode's start (power-up, after a stop). */\n"
            "void fluidroll_policy_reset(fluidroll_policy_state *state);\n\n"
            "/* One control step: the observation (manifest.json gives each entry's meaning and unit) in, the\n"
            "   action in [-1, 1] out; call once per control period. */\n"
            "float fluidroll_policy_step(fluidroll_policy_state *state, const float obs[FLUIDROLL_POLICY_OBS_SIZE]);\n"
            "\n#endif\n")


_MAIN = r"""/* The policy process of the hardware-in-the-loop harness (python -m fluidroll_env.hil):
   reads one line per step from stdin and answers one line on stdout.
     "reset"              -> "ok"             (fluidroll_policy_reset)
     "<k> o_1 ... o_N"    -> "<k> <action>"   (fluidroll_policy_step; k is the step's number)
     anything else        -> "error <what>"                                                   */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fluidroll_policy.h"

int main(void)
{
    static char line[65536];
    fluidroll_policy_state state;
    fluidroll_policy_reset(&state);
    while (fgets(line, sizeof line, stdin) != NULL) {
        if (strncmp(line, "reset", 5) == 0) {
            fluidroll_policy_reset(&state);
            fputs("ok\n", stdout);
            fflush(stdout);
            continue;
        }
        char *p = line, *end = NULL;
        long k = strtol(p, &end, 10);
        float obs[FLUIDROLL_POLICY_OBS_SIZE];
        int n = 0;
        if (end != p) {
            for (n = 0; n < FLUIDROLL_POLICY_OBS_SIZE; ++n) {
                p = end;
                obs[n] = strtof(p, &end);
                if (end == p) break;
            }
        }
        if (n < FLUIDROLL_POLICY_OBS_SIZE) {
            printf("error expected a step number and %d observation values\n", FLUIDROLL_POLICY_OBS_SIZE);
        } else {
            printf("%ld %.9g\n", k, (double)fluidroll_policy_step(&state, obs));
        }
        fflush(stdout);
    }
    return 0;
}
"""

_BENCH = r"""/* Times fluidroll_policy_step on this computer: prints nanoseconds per call. */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fluidroll_policy.h"

#define INPUTS 64

int main(int argc, char **argv)
{
    long calls = argc > 1 ? atol(argv[1]) : 200000;
    static float obs[INPUTS][FLUIDROLL_POLICY_OBS_SIZE];
    for (int i = 0; i < INPUTS; ++i)
        for (int j = 0; j < FLUIDROLL_POLICY_OBS_SIZE; ++j) obs[i][j] = 0.9f * sinf(0.7f * (float)i + 1.3f * (float)j);
    fluidroll_policy_state state;
    fluidroll_policy_reset(&state);
    volatile float sink = 0.0f;
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (long c = 0; c < calls; ++c) {
        if (c % 200 == 0) fluidroll_policy_reset(&state);
        sink += fluidroll_policy_step(&state, obs[c % INPUTS]);
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double ns = (double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec);
    printf("%.3f\n", ns / (double)calls);
    return sink == 12345.0f;
}
"""


def c_sources(program: Program, comment: str, dt: float) -> dict[str, str]:
    """The files of a C export: `HEADER`, `SOURCE`, `MAIN` and `BENCH`, name → text."""
    comment = comment.replace("*/", "* /")
    return {HEADER: _header(program, comment, dt), SOURCE: _source(program, comment), MAIN: _MAIN, BENCH: _BENCH}
