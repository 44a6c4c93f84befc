/* x64_emit.c: the scalar x86-64 JIT: a GP program becomes one function
 * void f(const int32_t *x, int32_t *y, size_t n) (SysV ABI) that loops over
 * the n cases with the 8 GP registers held in hardware registers.
 *
 * Style after tinycc's x86_64-gen.c: registers are an enum of hardware
 * numbers, REX_B/LOW3 split them, one helper writes REX and one ModRM, and
 * every line that emits bytes names its instruction in a comment.  The
 * encodings are data (enc[] below: opcode, /digit, short forms, name); the
 * emitter can only emit what that table describes, and the table's names
 * are the whitelist the tests check every decoded instruction against.
 *
 * Generated code:
 *
 *     push rbx; push rbp; push r12          callee-saved registers we use
 *     mov r10, rdi; mov r11, rsi; mov r12, rdx
 *   loop:
 *     mov <gp i>, dword ptr [r10 + 4i]      inputs that the program reads
 *     xor <gp j>, <gp j>                    other registers it reads: 0
 *     ...one to three instructions per GP instruction...
 *     mov dword ptr [r11 + 4i], <gp i>      outputs
 *     add r10, 4k; add r11, 4m; dec r12; jne loop
 *     pop r12; pop rbp; pop rbx; ret
 *
 Semantics: 32-bit operations wrap and imul r32 keeps the low 32 bits (the
 * machine's ADD, SUB, MUL); x86 masks a 32-bit shift count by 31, which is
 * the machine's `x & 31` (docs/design.md), for shl/shr and for BMI2 shlx/shrx.
 * Without BMI2, a shift by a register moves the count to ecx first (ecx holds
 * no GP register), before rd may be overwritten.  SUB with rd == rt != rs is
 * neg rd; add rd, rs.
 *
 * Instruction selection (emit_gp) in the few-instructions order: in place
 * when rd == rs (or rd == rt for the commutative ops); 3-operand forms where
 * x86 has them (lea for ADD and SUB of an immediate and ADD of registers,
 * imul r, r, imm, shlx/shrx); and register renaming: when rs (or rt of a
 * commutative op) is read for the last time, the result is computed in its
 * hardware register, which from then on holds rd (the map in
 * emit_function), saving the mov.  Liveness is one backward pass.  Zero and
 * identity cases (x ^ x, x - x, AND 0, MUL 0 -> xor r, r; +0, <<0, MUL 1,
 * x | x, x & x -> a copy or a rename) cost at most one mov.  Every
 * instruction is still executed: no dead-code elimination, so that the
 * "jit" backend measures the program it was given.
 *
 * The listing is produced by the same emitting code, one line per
 * instruction as it is emitted.  Formatting text costs far more than
 * emitting bytes, so cgps_compile emits without it and cgps_fn_render_listing
 * emits the program again with the listing on, into scratch memory, and
 * checks that the bytes are identical to the ones that run.
 */
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"
#include "x86_regs.h"


/* ---- registers: hardware numbers (x86_regs.h) ---- */

/* Where the GP registers r0..r7 live for the whole run: six registers that
 * need no REX prefix, then r8d and r9d.  rcx is scratch (shift counts). */
static const uint8_t gp_hw[CGPS_NREGS] = {RAX, RDX, RBX, RBP, RSI, RDI, R8, R9};
#define X_PTR R10   /* the current case's inputs */
#define Y_PTR R11   /* its outputs */
#define COUNT R12   /* cases left (callee-saved: pushed) */
#define SCRATCH RCX


/* ---- the encodings, as data: the whitelist ---- */
enum kind {
    K_ADD, K_OR, K_AND, K_SUB, K_XOR, K_MOV, K_IMUL, K_SHL, K_SHR,
    K_DEC, K_PUSH, K_POP, K_JNE, K_RET, K_LEA, K_SHLX, K_SHRX, K_NEG, N_KINDS
};

/* Forms an entry allows (a bit each). */
#define F_RR 0x01     /* op r/m32, r32 (register-register, MR form) */
#define F_RI 0x02     /* op r/m32, imm (0x83 ib / 0x81 id / eax short form) */
#define F_RR64 0x04   /* the same with REX.W */
#define F_RI64 0x08
#define F_LOAD 0x10   /* mov r32, dword ptr [base + disp8] */
#define F_STORE 0x20  /* mov dword ptr [base + disp8], r32 */
#define F_IMUL 0x40   /* imul r32, r/m32 and imul r32, r/m32, imm */
#define F_SHIFT 0x80  /* op r/m32, cl / 1 / imm8 */
#define F_ONE 0x100   /* one fixed encoding with a register operand or none */
#define F_LEA 0x200   /* lea r32, [base + index] / [base + disp] */
#define F_VEX 0x400   /* BMI2 shlx/shrx r32, r/m32, r32 */

static const struct encoding {
    const char *name;
    unsigned forms;
    uint8_t mr;       /* opcode of op r/m, r */
    uint8_t digit;    /* ModRM.reg of the 0x81/0x83 (ALU), 0xC1/0xD1/0xD3 (shift) or 0xFF group */
    uint8_t acc;      /* op eax, imm32 short form (0 = none) */
} enc[N_KINDS] = {
    [K_ADD] = {"add", F_RR | F_RI | F_RI64, 0x01, 0, 0x05},
    [K_OR] = {"or", F_RR | F_RI, 0x09, 1, 0x0D},
    [K_AND] = {"and", F_RR | F_RI, 0x21, 4, 0x25},
    [K_SUB] = {"sub", F_RR | F_RI, 0x29, 5, 0x2D},
    [K_XOR] = {"xor", F_RR | F_RI, 0x31, 6, 0x35},
    [K_MOV] = {"mov", F_RR | F_RR64 | F_LOAD | F_STORE, 0x89, 0, 0},
    [K_IMUL] = {"imul", F_IMUL, 0, 0, 0},
    [K_SHL] = {"shl", F_SHIFT, 0, 4, 0},
    [K_SHR] = {"shr", F_SHIFT, 0, 5, 0},
    [K_DEC] = {"dec", F_ONE, 0xFF, 1, 0},
    [K_PUSH] = {"push", F_ONE, 0x50, 0, 0},
    [K_POP] = {"pop", F_ONE, 0x58, 0, 0},
    [K_JNE] = {"jne", F_ONE, 0x75, 0, 0},
    [K_RET] = {"ret", F_ONE, 0xC3, 0, 0},
    [K_LEA] = {"lea", F_LEA, 0x8D, 0, 0},
    [K_SHLX] = {"shlx", F_VEX, 0xF7, 1, 0},   /* digit: VEX.pp 66 */
    [K_SHRX] = {"shrx", F_VEX, 0xF7, 3, 0},   /* digit: VEX.pp F2 */
    [K_NEG] = {"neg", F_ONE, 0xF7, 3, 0},
};

/* GP opcode -> the x86 instruction that does it (docs/design.md order). */
static const uint8_t gp_kind[8] = {K_ADD, K_SUB, K_IMUL, K_SHL, K_SHR, K_XOR, K_OR, K_AND};

const char *cgps_x64_whitelist(void)
{
    static _Thread_local char list[128];
    size_t n = 0;
    for (int k = 0; k < N_KINDS; k++)
        n += (size_t)snprintf(list + n, sizeof list - n, "%s%s", k ? " " : "", enc[k].name);
    return list;
}

/* ---- the emitter state ---- */

typedef struct {
    cgps_codebuf cb;
    cgps_text *list;  /* NULL: no listing */
    int refused;      /* an instruction outside the table was asked for */
    int bmi2;         /* shifts by register with shlx/shrx */
} emitter;

static inline int allowed(emitter *e, int k, unsigned form)
{
    if (k < 0 || k >= N_KINDS || !(enc[k].forms & form)) {
        e->refused = 1;
        return 0;
    }
    return 1;
}

/* Encoders take the write cursor q and return it moved past what they
 * wrote, so that it stays in a register: kept in e->cb.len, every byte store
 * (which may alias the emitter) would force a store-to-load round trip, and
 * those chain from one instruction to the next.  Bounds: emit_function
 * checks the room once per GP instruction (GP_MAX_BYTES), before the frame
 * (FRAME_MAX_BYTES) and encode_gp its buffer. */
#define B(v) (*q++ = (uint8_t)(v))
/* Encoders are inlined into the emitter loop; their listing halves stay out
 * of the way (the listing is made only on request, see the top). */
#define ENCODER static inline __attribute__((always_inline))
#define LISTING static void __attribute__((noinline, cold))

static inline uint8_t *put32(uint8_t *q, uint32_t v)
{
    memcpy(q, &v, 4);  /* little-endian, like x86 */
    return q + 4;
}

/* REX prefix, only when a bit is set: W (64-bit), R (ModRM.reg), B (ModRM.rm).
 * Written always, kept when needed: random programs make the branch
 * unpredictable. */
static inline uint8_t *rex(uint8_t *q, int w, int reg, int rm)
{
    int v = w << 3 | REX_B(reg) << 2 | REX_B(rm);
    *q = (uint8_t)(0x40 | v);
    return q + (v != 0);
}

static inline uint8_t *modrm(uint8_t *q, int mod, int reg, int rm)
{
    *q = (uint8_t)(mod << 6 | LOW3(reg) << 3 | LOW3(rm));
    return q + 1;
}

/* Capstone's way of printing an immediate: decimal up to 9, else hex. */
static void imm_text(char *s, size_t n, long v)
{
    if (v > 9)
        snprintf(s, n, "0x%lx", v);
    else
        snprintf(s, n, "%ld", v);
}

static void list_line(emitter *e, size_t at, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

LISTING list_line(emitter *e, size_t at, const char *fmt, ...)
{
    char ops[96];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(ops, sizeof ops, fmt, ap);
    va_end(ap);
    cgps_text_printf(e->list, "%zx\t%s\n", at, ops);
}

/* ---- instructions, one encoder per form of the table ---- */

/* op dst, src (32 or 64 bits): ADD OR AND SUB XOR MOV */
LISTING list_op_rr(emitter *e, size_t at, int k, int w, int dst, int src)
{
    list_line(e, at, "%s %s, %s", enc[k].name, (w ? X86_NAME64 : X86_NAME32)[dst],
              (w ? X86_NAME64 : X86_NAME32)[src]);
}

ENCODER uint8_t *op_rr(emitter *e, uint8_t *q, int k, int w, int dst, int src)
{
    size_t at = (size_t)(q - e->cb.p);
    if (!allowed(e, k, w ? F_RR64 : F_RR))
        return q;
    q = rex(q, w, src, dst);          /* REX.W/R/B */
    B(enc[k].mr);                 /* add/or/and/sub/xor/mov r/m, r */
    q = modrm(q, 3, src, dst);        /* dst, src */
    if (__builtin_expect(e->list != NULL, 0))
        list_op_rr(e, at, k, w, dst, src);
    return q;
}

/* op dst, imm (32 or 64 bits): ADD OR AND SUB XOR, the short forms GNU as picks */
LISTING list_op_ri(emitter *e, size_t at, int k, int w, int dst, int32_t imm)
{
    char s[24];
    imm_text(s, sizeof s, imm);
    list_line(e, at, "%s %s, %s", enc[k].name, (w ? X86_NAME64 : X86_NAME32)[dst], s);
}

ENCODER uint8_t *op_ri(emitter *e, uint8_t *q, int k, int w, int dst, int32_t imm)
{
    size_t at = (size_t)(q - e->cb.p);
    if (!allowed(e, k, w ? F_RI64 : F_RI))
        return q;
    if (imm >= -128 && imm <= 127) {
        q = rex(q, w, 0, dst);        /* REX.W/B */
        B(0x83);                  /* op r/m, imm8 (sign-extended) */
        q = modrm(q, 3, enc[k].digit, dst);  /* ModRM: /digit, register */
        B(imm);                   /* ib */
    } else if (dst == RAX) {
        q = rex(q, w, 0, 0);          /* REX.W */
        B(enc[k].acc);            /* op eax, imm32 */
        q = put32(q, (uint32_t)imm);  /* id */
    } else {
        q = rex(q, w, 0, dst);        /* REX.W/B */
        B(0x81);                  /* op r/m, imm32 */
        q = modrm(q, 3, enc[k].digit, dst);  /* ModRM: /digit, register */
        q = put32(q, (uint32_t)imm);  /* id */
    }
    if (__builtin_expect(e->list != NULL, 0))
        list_op_ri(e, at, k, w, dst, imm);
    return q;
}

/* mov dst32, dword ptr [base + disp] / mov dword ptr [base + disp], src32.
 * base is r10 or r11 here: no SIB byte, and disp 0 needs no displacement. */
LISTING list_mov_mem(emitter *e, size_t at, int store, int r, int base, int disp)
{
    char m[40], s[24];
    imm_text(s, sizeof s, disp);
    if (disp)
        snprintf(m, sizeof m, "dword ptr [%s + %s]", X86_NAME64[base], s);
    else
        snprintf(m, sizeof m, "dword ptr [%s]", X86_NAME64[base]);
    if (store)
        list_line(e, at, "mov %s, %s", m, X86_NAME32[r]);
    else
        list_line(e, at, "mov %s, %s", X86_NAME32[r], m);
}

ENCODER uint8_t *mov_mem(emitter *e, uint8_t *q, int store, int r, int base, int disp)
{
    size_t at = (size_t)(q - e->cb.p);
    if (!allowed(e, K_MOV, store ? F_STORE : F_LOAD))
        return q;
    if (LOW3(base) == LOW3(RSP) || LOW3(base) == LOW3(RBP) || disp < 0 || disp > 127) {
        e->refused = 1;
        return q;
    }
    q = rex(q, 0, r, base);           /* REX.R/B */
    B(store ? 0x89 : 0x8B);       /* mov r/m32, r32 / mov r32, r/m32 */
    if (disp) {
        q = modrm(q, 1, r, base);     /* [base + disp8] */
        B(disp);  /* disp8 */
    } else {
        q = modrm(q, 0, r, base);     /* [base] */
    }
    if (__builtin_expect(e->list != NULL, 0))
        list_mov_mem(e, at, store, r, base, disp);
    return q;
}

/* imul dst, src */
LISTING list_imul_rr(emitter *e, size_t at, int dst, int src)
{
    list_line(e, at, "imul %s, %s", X86_NAME32[dst], X86_NAME32[src]);
}

ENCODER uint8_t *imul_rr(emitter *e, uint8_t *q, int dst, int src)
{
    size_t at = (size_t)(q - e->cb.p);
    if (!allowed(e, K_IMUL, F_IMUL))
        return q;
    q = rex(q, 0, dst, src);          /* REX.R/B */
    B(0x0F); B(0xAF);             /* imul r32, r/m32 */
    q = modrm(q, 3, dst, src);  /* ModRM: dst, src */
    if (__builtin_expect(e->list != NULL, 0))
        list_imul_rr(e, at, dst, src);
    return q;
}

/* imul dst, src, imm */
LISTING list_imul_rri(emitter *e, size_t at, int dst, int src, int32_t imm)
{
    char s[24];
    imm_text(s, sizeof s, imm);
    list_line(e, at, "imul %s, %s, %s", X86_NAME32[dst], X86_NAME32[src], s);
}

ENCODER uint8_t *imul_rri(emitter *e, uint8_t *q, int dst, int src, int32_t imm)
{
    size_t at = (size_t)(q - e->cb.p);
    if (!allowed(e, K_IMUL, F_IMUL))
        return q;
    q = rex(q, 0, dst, src);          /* REX.R/B */
    if (imm >= -128 && imm <= 127) {
        B(0x6B);                  /* imul r32, r/m32, imm8 */
        q = modrm(q, 3, dst, src);  /* ModRM: dst, src */
        B(imm);                   /* ib */
    } else {
        B(0x69);                  /* imul r32, r/m32, imm32 */
        q = modrm(q, 3, dst, src);  /* ModRM: dst, src */
        q = put32(q, (uint32_t)imm);  /* id */
    }
    if (__builtin_expect(e->list != NULL, 0))
        list_imul_rri(e, at, dst, src, imm);
    return q;
}

/* shl/shr dst, cl (count < 0) or dst, count */
LISTING list_shift(emitter *e, size_t at, int k, int dst, int count)
{
    char s[24];
    imm_text(s, sizeof s, count);
    list_line(e, at, "%s %s, %s", enc[k].name, X86_NAME32[dst], count < 0 ? "cl" : s);
}

ENCODER uint8_t *shift(emitter *e, uint8_t *q, int k, int dst, int count)
{
    size_t at = (size_t)(q - e->cb.p);
    if (!allowed(e, k, F_SHIFT))
        return q;
    q = rex(q, 0, 0, dst);            /* REX.B */
    if (count < 0) {
        B(0xD3);                  /* shl/shr r/m32, cl */
        q = modrm(q, 3, enc[k].digit, dst);  /* ModRM: /digit, register */
    } else if (count == 1) {
        B(0xD1);                  /* shl/shr r/m32, 1 */
        q = modrm(q, 3, enc[k].digit, dst);  /* ModRM: /digit, register */
    } else {
        B(0xC1);                  /* shl/shr r/m32, imm8 */
        q = modrm(q, 3, enc[k].digit, dst);  /* ModRM: /digit, register */
        B(count);                 /* ib */
    }
    if (__builtin_expect(e->list != NULL, 0))
        list_shift(e, at, k, dst, count);
    return q;
}

/* push r64 / pop r64 / dec r64 */
LISTING list_op_r64(emitter *e, size_t at, int k, int r)
{
    list_line(e, at, "%s %s", enc[k].name, X86_NAME64[r]);
}

ENCODER uint8_t *op_r64(emitter *e, uint8_t *q, int k, int r)
{
    size_t at = (size_t)(q - e->cb.p);
    if (!allowed(e, k, F_ONE) || (k != K_PUSH && k != K_POP && k != K_DEC)) {
        e->refused = 1;
        return q;
    }
    if (k == K_DEC) {
        q = rex(q, 1, 0, r);          /* REX.W/B */
        B(0xFF);                  /* dec r/m64 */
        q = modrm(q, 3, enc[k].digit, r);  /* ModRM: /digit, register */
    } else {
        q = rex(q, 0, 0, r);          /* REX.B */
        B(enc[k].mr + LOW3(r));   /* push r64 / pop r64 */
    }
    if (__builtin_expect(e->list != NULL, 0))
        list_op_r64(e, at, k, r);
    return q;
}

/* jne target (backward, already emitted) */
LISTING list_jne_back(emitter *e, size_t at, size_t target)
{
    char s[24];
    imm_text(s, sizeof s, (long)target);
    list_line(e, at, "jne %s", s);
}

ENCODER uint8_t *jne_back(emitter *e, uint8_t *q, size_t target)
{
    size_t at = (size_t)(q - e->cb.p);
    if (!allowed(e, K_JNE, F_ONE))
        return q;
    long rel8 = (long)target - (long)(at + 2);
    if (rel8 >= -128) {
        B(0x75);                  /* jne rel8 */
        B(rel8);  /* rel8 */
    } else {
        B(0x0F); B(0x85);         /* jne rel32 */
        q = put32(q, (uint32_t)(int32_t)((long)target - (long)(at + 6)));  /* rel32 */
    }
    if (__builtin_expect(e->list != NULL, 0))
        list_jne_back(e, at, target);
    return q;
}

LISTING list_ret(emitter *e, size_t at)
{
    list_line(e, at, "ret");
}

ENCODER uint8_t *ret(emitter *e, uint8_t *q)
{
    size_t at = (size_t)(q - e->cb.p);
    if (!allowed(e, K_RET, F_ONE))
        return q;
    B(0xC3);                      /* ret */
    if (__builtin_expect(e->list != NULL, 0))
        list_ret(e, at);
    return q;
}

/* lea d32, [base + index] (index >= 0) or [base + disp]: the 3-operand add */
LISTING list_lea(emitter *e, size_t at, int d, int base, int index, int32_t disp)
{
    char m[48], s[24];
    imm_text(s, sizeof s, disp < 0 ? -(long)disp : disp);
    if (index >= 0)
        snprintf(m, sizeof m, "[%s + %s]", X86_NAME64[base], X86_NAME64[index]);
    else
        snprintf(m, sizeof m, "[%s %c %s]", X86_NAME64[base], disp < 0 ? '-' : '+', s);
    list_line(e, at, "lea %s, %s", X86_NAME32[d], m);
}

ENCODER uint8_t *lea(emitter *e, uint8_t *q, int d, int base, int index, int32_t disp)
{
    size_t at = (size_t)(q - e->cb.p);
    if (!allowed(e, K_LEA, F_LEA))
        return q;
    if (LOW3(base) == LOW3(RSP) || index == RSP) {  /* would need another SIB form */
        e->refused = 1;
        return q;
    }
    /* [rbp]/[r13] has no mod=00 form: those bases take a zero disp8 */
    int mod = disp == 0 && LOW3(base) != LOW3(RBP) ? 0 : disp >= -128 && disp <= 127 ? 1 : 2;
    if (index >= 0) {
        int v = REX_B(d) << 2 | REX_B(index) << 1 | REX_B(base);
        *q = (uint8_t)(0x40 | v); /* REX.R/X/B, kept when needed */
        q += v != 0;
        B(0x8D);                  /* lea r32, m */
        q = modrm(q, mod, d, 4);      /* SIB follows */
        B(LOW3(index) << 3 | LOW3(base));  /* SIB: scale 1, index, base */
    } else {
        q = rex(q, 0, d, base);       /* REX.R/B */
        B(0x8D);                  /* lea r32, m */
        q = modrm(q, mod, d, base);  /* ModRM: d, [base + disp] */
    }
    if (mod == 1)
        B(disp);                  /* disp8 */
    else if (mod == 2)
        q = put32(q, (uint32_t)disp); /* disp32 */
    if (__builtin_expect(e->list != NULL, 0))
        list_lea(e, at, d, base, index, disp);
    return q;
}

/* shlx/shrx d, s, t (BMI2): the 3-operand shift by any register, count & 31 */
LISTING list_shiftx(emitter *e, size_t at, int k, int d, int s, int t)
{
    int kx = k == K_SHL ? K_SHLX : K_SHRX;
    list_line(e, at, "%s %s, %s, %s", enc[kx].name, X86_NAME32[d], X86_NAME32[s], X86_NAME32[t]);
}

ENCODER uint8_t *shiftx(emitter *e, uint8_t *q, int k, int d, int s, int t)
{
    size_t at = (size_t)(q - e->cb.p);
    int kx = k == K_SHL ? K_SHLX : K_SHRX;
    if (!allowed(e, kx, F_VEX))
        return q;
    B(0xC4);                                  /* 3-byte VEX */
    B((!REX_B(d)) << 7 | 1 << 6 | (!REX_B(s)) << 5 | 0x02);  /* ~R ~X ~B, map 0F38 */
    B((~t & 15) << 3 | enc[kx].digit);        /* W0, ~vvvv = t, L0, pp (66: shlx, F2: shrx) */
    B(0xF7);                                  /* shlx/shrx r32, r/m32, r32 */
    q = modrm(q, 3, d, s);  /* ModRM: d, s */
    if (__builtin_expect(e->list != NULL, 0))
        list_shiftx(e, at, k, d, s, t);
    return q;
}

/* neg d32 */
LISTING list_neg(emitter *e, size_t at, int d)
{
    list_line(e, at, "neg %s", X86_NAME32[d]);
}

ENCODER uint8_t *neg(emitter *e, uint8_t *q, int d)
{
    size_t at = (size_t)(q - e->cb.p);
    if (!allowed(e, K_NEG, F_ONE))
        return q;
    q = rex(q, 0, 0, d);              /* REX.B */
    B(0xF7);                      /* neg r/m32 */
    q = modrm(q, 3, enc[K_NEG].digit, d);  /* ModRM: /3, d */
    if (__builtin_expect(e->list != NULL, 0))
        list_neg(e, at, d);
    return q;
}

/* ---- one GP instruction: rd = rs OP x on hardware registers ---- */

ENCODER uint8_t *copy(emitter *e, uint8_t *q, int d, int s)
{
    if (d != s)
        q = op_rr(e, q, K_MOV, 0, d, s);             /* mov d, s */
    return q;
}

ENCODER uint8_t *zero(emitter *e, uint8_t *q, int d)
{
    q = op_rr(e, q, K_XOR, 0, d, d);                 /* xor d, d: 0, and no dependency */
    return q;
}

#define RETURN(where) do { *qp = q; return (where); } while (0)

/* Where the result of emit_gp is: in d, or in the register of rs or rt,
 * whose value died there (the caller then swaps the two in its map). */
enum { IN_D = 0, IN_S, IN_T };

/* rd = rs OP x with d, s (and t = x unless is_imm) hardware registers.
 * s_dies / t_dies: the value of rs / rt is not read again (and rs, rt are
 * not rd); the result may then be computed in place, which saves the mov. */
ENCODER int emit_gp(emitter *e, uint8_t **qp, int op, int d, int s, int is_imm, int x, int s_dies, int t_dies)
{
    uint8_t *q = *qp;
    int k = gp_kind[op];
    if (is_imm) {
        int identity = 0;
        switch (op) {
        case OP_MUL:
            if (x == 0) {
                q = zero(e, q, d);
                RETURN(IN_D);
            }
            if (x != 1) {
                q = imul_rri(e, q, d, s, x);         /* imul d, s, x */
                RETURN(IN_D);
            }
            identity = 1;
            break;
        case OP_AND:
            if (x == 0) {
                q = zero(e, q, d);
                RETURN(IN_D);
            }
            break;
        case OP_SHL:
        case OP_SHR:
            x &= 31;
            identity = x == 0;
            break;
        default:                              /* ADD SUB XOR OR */
            identity = x == 0;
        }
        if (identity) {
            if (d == s || !s_dies) {
                q = copy(e, q, d, s);
                RETURN(IN_D);
            }
            RETURN(IN_S);                      /* rd is now where rs was */
        }
        int at = d;
        if (d != s && s_dies) {
            at = s;
        } else if (d != s && (op == OP_ADD || op == OP_SUB)) {
            q = lea(e, q, d, s, -1, op == OP_SUB ? -x : x);   /* lea d, [s +- x] */
            RETURN(IN_D);
        } else {
            q = copy(e, q, d, s);
        }
        if (op == OP_SHL || op == OP_SHR)
            q = shift(e, q, k, at, x);               /* shl/shr at, x & 31 */
        else
            q = op_ri(e, q, k, 0, at, x);            /* op at, x */
        RETURN(at == d ? IN_D : IN_S);
    }

    int t = x;
    if ((op == OP_SUB || op == OP_XOR) && s == t) {
        q = zero(e, q, d);
        RETURN(IN_D);
    }
    if ((op == OP_AND || op == OP_OR) && s == t) {
        if (d == s || !s_dies) {
            q = copy(e, q, d, s);
            RETURN(IN_D);
        }
        RETURN(IN_S);
    }
    if (op == OP_SHL || op == OP_SHR) {
        if (e->bmi2) {
            q = shiftx(e, q, k, d, s, t);            /* shlx/shrx d, s, t */
            RETURN(IN_D);
        }
        q = op_rr(e, q, K_MOV, 0, SCRATCH, t);       /* mov ecx, t (before d changes) */
        int at = d != s && s_dies ? s : d;
        q = copy(e, q, at, s);
        q = shift(e, q, k, at, -1);                  /* shl/shr at, cl */
        RETURN(at == d ? IN_D : IN_S);
    }
    if (op == OP_SUB) {
        if (d == s) {
            q = op_rr(e, q, K_SUB, 0, d, t);         /* sub d, t */
        } else if (s_dies) {
            q = op_rr(e, q, K_SUB, 0, s, t);         /* sub s, t */
            RETURN(IN_S);
        } else if (d == t) {
            q = neg(e, q, d);                        /* neg d: -t */
            q = op_rr(e, q, K_ADD, 0, d, s);         /* add d, s: s - t */
        } else {
            q = copy(e, q, d, s);
            q = op_rr(e, q, K_SUB, 0, d, t);         /* sub d, t */
        }
        RETURN(IN_D);
    }
    /* ADD MUL XOR OR AND commute: d = s op t = t op s */
    int at = d, other = t, where = IN_D;
    if (d == s) {
        other = t;
    } else if (d == t) {
        other = s;
    } else if (s_dies) {
        at = s, other = t, where = IN_S;
    } else if (t_dies) {
        at = t, other = s, where = IN_T;
    } else if (op == OP_ADD) {
        q = lea(e, q, d, s, t, 0);                   /* lea d, [s + t] */
        RETURN(IN_D);
    } else {
        q = copy(e, q, d, s);
    }
    if (op == OP_MUL)
        q = imul_rr(e, q, at, other);                /* imul at, other */
    else
        q = op_rr(e, q, k, 0, at, other);            /* op at, other */
    RETURN(where);
}

/* ---- the whole function ---- */

/* Bytes of code, at most: a GP instruction takes up to 10 (mov + op with
 * imm32), the frame around the body 123 (pushes 4, movs 9, loads 32, zeroing
 * 24, stores 32, adds 8, dec 3, jne 6, pops 4, ret 1). */
#define GP_MAX_BYTES 16
#define FRAME_MAX_BYTES 160
#define TAIL_MAX_BYTES 64   /* stores 32, adds 8, dec 3, jne 6, pops 4, ret 1 */
static size_t max_code_bytes(size_t n_words) { return FRAME_MAX_BYTES + n_words * GP_MAX_BYTES; }

/* Bits of the registers whose value is read later (before being written),
 * after each instruction; the outputs are read at the end.  Returns those
 * live before the first: the registers to set before the body (inputs it
 * reads, zeros it reads, outputs it never writes). */
static unsigned live_after(const uint32_t *words, size_t n_words, int n_outputs, uint8_t *live)
{
    unsigned l = (1u << n_outputs) - 1;
    for (size_t i = n_words; i-- > 0;) {
        uint32_t w = words[i];
        live[i] = (uint8_t)l;
        l &= ~(1u << CGPS_RD(w));
        l |= 1u << CGPS_RS(w);
        if (!CGPS_IMMFLAG(w))
            l |= 1u << CGPS_X(w);
    }
    return l;
}

static void emit_function(emitter *e, const uint32_t *words, size_t n_words, int k, int m)
{
    uint8_t live[CGPS_MAX_WORDS];
    uint8_t map[CGPS_NREGS];      /* GP register -> the hardware register holding it now */
    memcpy(map, gp_hw, sizeof map);
    unsigned need = live_after(words, n_words, m, live);
    uint8_t *q = e->cb.p + e->cb.len;
    const uint8_t *end = e->cb.p + e->cb.cap;
    if (end - q < FRAME_MAX_BYTES) {
        e->cb.overflow = 1;
        return;
    }

    q = op_r64(e, q, K_PUSH, RBX);                   /* push rbx */
    q = op_r64(e, q, K_PUSH, RBP);                   /* push rbp */
    q = op_r64(e, q, K_PUSH, COUNT);                 /* push r12 */
    q = op_rr(e, q, K_MOV, 1, X_PTR, RDI);           /* mov r10, rdi: x */
    q = op_rr(e, q, K_MOV, 1, Y_PTR, RSI);           /* mov r11, rsi: y */
    q = op_rr(e, q, K_MOV, 1, COUNT, RDX);           /* mov r12, rdx: n (>= 1) */
    size_t loop = (size_t)(q - e->cb.p);
    for (int i = 0; i < CGPS_NREGS; i++) {
        if (!(need >> i & 1))
            continue;
        if (i < k)
            q = mov_mem(e, q, 0, gp_hw[i], X_PTR, 4 * i);   /* mov r_i, [r10 + 4i] */
        else
            q = zero(e, q, gp_hw[i]);                     /* xor r_i, r_i */
    }
    /* Registers move between hardware registers as the body goes (a result
     * computed in place of a dead operand); the map says where each is.  Any
     * map is fine at the end: only the stores read it, and the next case
     * starts again from gp_hw, setting every register it reads. */
    for (size_t i = 0; i < n_words; i++) {
        uint32_t w = words[i];
        int rd = CGPS_RD(w), rs = CGPS_RS(w), is_imm = CGPS_IMMFLAG(w), rt = CGPS_X(w);
        int s_dies = rs != rd && !(live[i] >> rs & 1);
        int t_dies = !is_imm && rt != rd && !(live[i] >> rt & 1);
        if (end - q < GP_MAX_BYTES + TAIL_MAX_BYTES) {
            e->cb.overflow = 1;
            return;
        }
        int where = emit_gp(e, &q, CGPS_OP(w), map[rd], map[rs], is_imm,
                            is_imm ? rt : map[rt], s_dies, t_dies);
        int other = where == IN_S ? rs : where == IN_T ? rt : rd;
        uint8_t tmp = map[rd];
        map[rd] = map[other];
        map[other] = tmp;
    }
    for (int i = 0; i < m; i++)
        q = mov_mem(e, q, 1, map[i], Y_PTR, 4 * i);       /* mov [r11 + 4i], r_i */
    q = op_ri(e, q, K_ADD, 1, X_PTR, 4 * k);         /* add r10, 4k */
    q = op_ri(e, q, K_ADD, 1, Y_PTR, 4 * m);         /* add r11, 4m */
    q = op_r64(e, q, K_DEC, COUNT);                  /* dec r12 */
    q = jne_back(e, q, loop);                        /* jne loop */
    q = op_r64(e, q, K_POP, COUNT);                  /* pop r12 */
    q = op_r64(e, q, K_POP, RBP);                    /* pop rbp */
    q = op_r64(e, q, K_POP, RBX);                    /* pop rbx */
    q = ret(e, q);                                   /* ret */
    e->cb.len = (size_t)(q - e->cb.p);
}

/* ---- CPU features ---- */


static int bmi2_mode = -1;  /* -1: use it when the CPU has it */

int cgps_x64_set_bmi2(int mode)
{
    if (mode == 1 && !cgps_cpu_has_bmi2())
        return cgps_fail(CGPS_ERR_UNSUPPORTED, "this CPU has no BMI2 (shlx/shrx)");
    if (mode >= -1 && mode <= 1)
        __atomic_store_n(&bmi2_mode, mode, __ATOMIC_RELAXED);
    else if (mode != 2)
        return cgps_fail(CGPS_ERR_ARG, "mode must be -1, 0, 1 or 2 (query), got %d", mode);
    int m = __atomic_load_n(&bmi2_mode, __ATOMIC_RELAXED);
    return m < 0 ? cgps_cpu_has_bmi2() : m;
}

static int emitter_status(const emitter *e)
{
    if (e->refused)
        return cgps_fail(CGPS_ERR_WHITELIST, "the x86-64 emitter refused an instruction "
                                             "outside its table");
    if (e->cb.overflow)
        return cgps_fail(CGPS_ERR_CODE_SPACE, "generated code overflows its %zu-byte buffer",
                         e->cb.cap);
    return CGPS_OK;
}

typedef void (*entry_fn)(const int32_t *x, int32_t *y, size_t n);

static int x64_run(cgps_fn *fn, const int32_t *x, int32_t *y, size_t n_cases)
{
    if (n_cases == 0)
        return CGPS_OK;
    /* Never run unsealed code: seal (with every program finished beside it)
     * on first use. */
    if (!cgps_xmem_is_exec(fn->slot)) {
        int rc = cgps_xmem_make_exec(fn->slot);
        if (rc < 0)
            return rc;
    }
    ((entry_fn)fn->entry)(x, y, n_cases);
    return CGPS_OK;
}

static void x64_run_cases(cgps_fn *fn, const cgps_cases *c, size_t start, size_t count,
                          int32_t *y)
{
    if (count)
        ((entry_fn)fn->entry)(c->rows + start * (size_t)c->k, y, count);
}

/* What the program is, kept to emit it again for the listing. */
static int render_listing(cgps_fn *fn);

struct x64_aux {
    int bmi2;
    size_t n_words;
    uint32_t words[];
};

int cgps_x64_compile(const uint32_t *words, size_t n_words, cgps_fn *fn)
{
    struct x64_aux *aux = malloc(sizeof *aux + n_words * sizeof *words);
    if (!aux)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory");
    aux->n_words = n_words;
    aux->bmi2 = cgps_x64_set_bmi2(2);
    if (n_words)
        memcpy(aux->words, words, n_words * sizeof *words);
    fn->aux = aux;

    /* Emit into scratch on the stack, then copy the bytes into code memory. */
    uint8_t scratch[FRAME_MAX_BYTES + CGPS_MAX_WORDS * GP_MAX_BYTES];
    size_t cap = max_code_bytes(n_words);
    emitter e = {.cb = {.p = scratch, .cap = cap}, .bmi2 = aux->bmi2};
    emit_function(&e, words, n_words, fn->n_inputs, fn->n_outputs);
    int rc = emitter_status(&e);
    if (rc < 0)
        return rc;
    uint8_t *p;
    if ((rc = cgps_xmem_copy_in(scratch, e.cb.len, &fn->slot, &p)) < 0)
        return rc;
    fn->entry = p;
    fn->code = p;
    fn->code_size = e.cb.len;
    fn->run = x64_run;
    fn->run_cases = x64_run_cases;
    fn->render_listing = render_listing;
    return CGPS_OK;
}

static int render_listing(cgps_fn *fn)
{
    const struct x64_aux *aux = fn->aux;
    size_t cap = max_code_bytes(aux->n_words);
    uint8_t *scratch = malloc(cap);
    if (!scratch)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory");
    emitter e = {.cb = {.p = scratch, .cap = cap}, .list = &fn->listing, .bmi2 = aux->bmi2};
    emit_function(&e, aux->words, aux->n_words, fn->n_inputs, fn->n_outputs);
    int rc = emitter_status(&e);
    if (rc == CGPS_OK && (e.cb.len != fn->code_size || memcmp(scratch, fn->code, e.cb.len)))
        rc = cgps_fail(CGPS_ERR_ARG, "internal error: the listing pass emitted other bytes");
    free(scratch);
    return rc;
}

/* ---- the limit kernel (limit.c) ----
 * void loop(uint64_t iterations): the words' operators and immediates, each
 * selected as a compile would for an instruction whose rd is its rs (all in
 * place), but on as many independent chains as the hardware registers hold:
 * instruction j updates accumulator j % 12 from r15, which is never
 * written; no loads or stores.  The cost of the instruction mix alone. */
static const uint8_t limit_acc[12] = {RAX, RDX, RBX, RBP, RSI, RDI, R8, R9, R10, R11, R13, R14};
#define LIMIT_OPND R15

int cgps_x64_limit_kernel(const uint32_t *words, size_t n_words, uint8_t **image, size_t *size)
{
    size_t cap = max_code_bytes(n_words);
    uint8_t *buf = malloc(cap);
    if (!buf)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory");
    emitter e = {.cb = {.p = buf, .cap = cap}, .bmi2 = cgps_x64_set_bmi2(2)};
    static const uint8_t saved[6] = {RBX, RBP, R12, R13, R14, R15};
    uint8_t *q = buf;
    for (int i = 0; i < 6; i++)
        q = op_r64(&e, q, K_PUSH, saved[i]);         /* push the callee-saved registers */
    q = op_rr(&e, q, K_MOV, 1, COUNT, RDI);          /* mov r12, rdi: iterations (>= 1) */
    for (int i = 0; i < 12; i++)
        q = zero(&e, q, limit_acc[i]);               /* xor acc, acc */
    q = zero(&e, q, LIMIT_OPND);                     /* xor r15d, r15d */
    size_t loop = (size_t)(q - buf);
    for (size_t i = 0; i < n_words; i++) {
        uint32_t w = words[i];
        int d = limit_acc[i % 12];
        emit_gp(&e, &q, CGPS_OP(w), d, d, CGPS_IMMFLAG(w),
                CGPS_IMMFLAG(w) ? CGPS_X(w) : LIMIT_OPND, 0, 0);
    }
    q = op_r64(&e, q, K_DEC, COUNT);                 /* dec r12 */
    q = jne_back(&e, q, loop);                       /* jne loop */
    for (int i = 5; i >= 0; i--)
        q = op_r64(&e, q, K_POP, saved[i]);          /* pop them */
    q = ret(&e, q);                                  /* ret */
    e.cb.len = (size_t)(q - buf);
    int rc = emitter_status(&e);
    if (rc < 0) {
        free(buf);
        return rc;
    }
    *image = buf;
    *size = e.cb.len;
    return CGPS_OK;
}

/* ---- one GP instruction alone, for the golden-table tests ---- */

static int is_gp_hw(int r)
{
    for (int i = 0; i < CGPS_NREGS; i++)
        if (gp_hw[i] == r)
            return 1;
    return 0;
}

int cgps_x64_gp_register(int gp)
{
    if (gp < 0 || gp >= CGPS_NREGS)
        return cgps_fail(CGPS_ERR_ARG, "GP register r%d is not r0..r7", gp);
    return gp_hw[gp];
}

int cgps_x64_encode_gp(int op, int hw_rd, int hw_rs, int is_imm, int x, uint8_t *buf, size_t cap)
{
    if (!buf)
        return cgps_fail(CGPS_ERR_ARG, "buf is NULL");
    if (op < 0 || op > 7)
        return cgps_fail(CGPS_ERR_ARG, "op %d is not 0..7", op);
    const char *bad = !is_gp_hw(hw_rd) ? "rd" : !is_gp_hw(hw_rs) ? "rs"
                      : !is_imm && !is_gp_hw(x) ? "rt" : NULL;
    if (bad)
        return cgps_fail(CGPS_ERR_ARG, "%s: hardware register %d does not hold a GP register "
                         "(those are rax rdx rbx rbp rsi rdi r8 r9 = 0 2 3 5 6 7 8 9)", bad,
                         bad[1] == 'd' ? hw_rd : bad[1] == 's' ? hw_rs : x);
    if (is_imm && (x < 0 || x > CGPS_IMM_MAX))
        return cgps_fail(CGPS_ERR_ARG, "immediate %d is not 0..%d", x, CGPS_IMM_MAX);
    uint8_t tmp[64], *q = tmp;   /* room for GP_MAX_BYTES */
    emitter e = {.cb = {.p = tmp, .cap = sizeof tmp}, .bmi2 = cgps_x64_set_bmi2(2)};
    emit_gp(&e, &q, op, hw_rd, hw_rs, is_imm, x, 0, 0);  /* as when rs and rt live on */
    e.cb.len = (size_t)(q - tmp);
    int rc = emitter_status(&e);
    if (rc < 0)
        return rc;
    if (e.cb.len > cap)
        return cgps_fail(CGPS_ERR_CODE_SPACE, "%zu bytes do not fit in %zu", e.cb.len, cap);
    memcpy(buf, tmp, e.cb.len);
    return (int)e.cb.len;
}
