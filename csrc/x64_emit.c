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
 * ecx is the scratch register: shift counts must be in cl, and SUB with
 * rd == rt (not rs) computes in ecx.  x86 masks a 32-bit shift count by 31,
 * which is the machine's `x & 31` (DESIGN.md); 32-bit operations wrap and
 * imul r32 keeps the low 32 bits, which are ADD, SUB, MUL of the machine.
 *
 * The listing is produced by the same emitting code, one line per
 * instruction as it is emitted.  Formatting text costs far more than
 * emitting bytes, so cgps_compile emits without it and cgps_fn_render_listing
 * emits the program again with the listing on, into scratch memory, and
 * checks that the bytes are identical to the ones that run.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

#if defined(__x86_64__)
#include <cpuid.h>
#endif

/* ---- registers: hardware numbers ---- */
enum reg {
    RAX = 0, RCX, RDX, RBX, RSP, RBP, RSI, RDI,
    R8, R9, R10, R11, R12, R13, R14, R15
};
#define REX_B(r) (((r) >> 3) & 1)  /* the REX extension bit of a register */
#define LOW3(r) ((r) & 7)          /* its ModRM/SIB field */

/* Where the GP registers r0..r7 live for the whole run: six registers that
 * need no REX prefix, then r8d and r9d.  rcx is scratch (shift counts). */
static const uint8_t gp_hw[CGPS_NREGS] = {RAX, RDX, RBX, RBP, RSI, RDI, R8, R9};
#define X_PTR R10   /* the current case's inputs */
#define Y_PTR R11   /* its outputs */
#define COUNT R12   /* cases left (callee-saved: pushed) */
#define SCRATCH RCX

static const char *const name32[16] = {
    "eax", "ecx", "edx", "ebx", "esp", "ebp", "esi", "edi",
    "r8d", "r9d", "r10d", "r11d", "r12d", "r13d", "r14d", "r15d"};
static const char *const name64[16] = {
    "rax", "rcx", "rdx", "rbx", "rsp", "rbp", "rsi", "rdi",
    "r8", "r9", "r10", "r11", "r12", "r13", "r14", "r15"};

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

/* GP opcode -> the x86 instruction that does it (DESIGN.md order). */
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
#define MAX_INS_BYTES 15  /* the longest x86 instruction */

typedef struct {
    cgps_codebuf cb;
    cgps_text *list;  /* NULL: no listing */
    int refused;      /* an instruction outside the table was asked for */
    int bmi2;         /* shifts by register with shlx/shrx */
} emitter;

/* One bounds check per instruction: room for the longest one. */
static inline int room(emitter *e)
{
    if (e->cb.cap - e->cb.len < MAX_INS_BYTES) {
        e->cb.overflow = 1;
        return 0;
    }
    return 1;
}

static inline int allowed(emitter *e, int k, unsigned form)
{
    if (k < 0 || k >= N_KINDS || !(enc[k].forms & form)) {
        e->refused = 1;
        return 0;
    }
    return room(e);
}

#define B(v) (e->cb.p[e->cb.len++] = (uint8_t)(v))

static inline void put32(emitter *e, uint32_t v)
{
    B(v); B(v >> 8); B(v >> 16); B(v >> 24);
}

/* REX prefix, only when a bit is set: W (64-bit), R (ModRM.reg), B (ModRM.rm). */
static inline void rex(emitter *e, int w, int reg, int rm)
{
    int v = w << 3 | REX_B(reg) << 2 | REX_B(rm);
    if (v)
        B(0x40 | v);
}

static inline void modrm(emitter *e, int mod, int reg, int rm)
{
    B(mod << 6 | LOW3(reg) << 3 | LOW3(rm));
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

static void list_line(emitter *e, size_t at, const char *fmt, ...)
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
static void op_rr(emitter *e, int k, int w, int dst, int src)
{
    size_t at = e->cb.len;
    if (!allowed(e, k, w ? F_RR64 : F_RR))
        return;
    rex(e, w, src, dst);          /* REX.W/R/B */
    B(enc[k].mr);                 /* add/or/and/sub/xor/mov r/m, r */
    modrm(e, 3, src, dst);        /* dst, src */
    if (e->list)
        list_line(e, at, "%s %s, %s", enc[k].name, (w ? name64 : name32)[dst],
                  (w ? name64 : name32)[src]);
}

/* op dst, imm (32 or 64 bits): ADD OR AND SUB XOR, the short forms GNU as picks */
static void op_ri(emitter *e, int k, int w, int dst, int32_t imm)
{
    size_t at = e->cb.len;
    if (!allowed(e, k, w ? F_RI64 : F_RI))
        return;
    if (imm >= -128 && imm <= 127) {
        rex(e, w, 0, dst);        /* REX.W/B */
        B(0x83);                  /* op r/m, imm8 (sign-extended) */
        modrm(e, 3, enc[k].digit, dst);
        B(imm);                   /* ib */
    } else if (dst == RAX) {
        rex(e, w, 0, 0);          /* REX.W */
        B(enc[k].acc);            /* op eax, imm32 */
        put32(e, (uint32_t)imm);  /* id */
    } else {
        rex(e, w, 0, dst);        /* REX.W/B */
        B(0x81);                  /* op r/m, imm32 */
        modrm(e, 3, enc[k].digit, dst);
        put32(e, (uint32_t)imm);  /* id */
    }
    if (e->list) {
        char s[24];
        imm_text(s, sizeof s, imm);
        list_line(e, at, "%s %s, %s", enc[k].name, (w ? name64 : name32)[dst], s);
    }
}

/* mov dst32, dword ptr [base + disp] / mov dword ptr [base + disp], src32.
 * base is r10 or r11 here: no SIB byte, and disp 0 needs no displacement. */
static void mov_mem(emitter *e, int store, int r, int base, int disp)
{
    size_t at = e->cb.len;
    if (!allowed(e, K_MOV, store ? F_STORE : F_LOAD))
        return;
    if (LOW3(base) == LOW3(RSP) || LOW3(base) == LOW3(RBP) || disp < 0 || disp > 127) {
        e->refused = 1;
        return;
    }
    rex(e, 0, r, base);           /* REX.R/B */
    B(store ? 0x89 : 0x8B);       /* mov r/m32, r32 / mov r32, r/m32 */
    if (disp) {
        modrm(e, 1, r, base);     /* [base + disp8] */
        B(disp);
    } else {
        modrm(e, 0, r, base);     /* [base] */
    }
    if (e->list) {
        char m[40], s[24];
        imm_text(s, sizeof s, disp);
        if (disp)
            snprintf(m, sizeof m, "dword ptr [%s + %s]", name64[base], s);
        else
            snprintf(m, sizeof m, "dword ptr [%s]", name64[base]);
        if (store)
            list_line(e, at, "mov %s, %s", m, name32[r]);
        else
            list_line(e, at, "mov %s, %s", name32[r], m);
    }
}

/* imul dst, src */
static void imul_rr(emitter *e, int dst, int src)
{
    size_t at = e->cb.len;
    if (!allowed(e, K_IMUL, F_IMUL))
        return;
    rex(e, 0, dst, src);          /* REX.R/B */
    B(0x0F); B(0xAF);             /* imul r32, r/m32 */
    modrm(e, 3, dst, src);
    if (e->list)
        list_line(e, at, "imul %s, %s", name32[dst], name32[src]);
}

/* imul dst, src, imm */
static void imul_rri(emitter *e, int dst, int src, int32_t imm)
{
    size_t at = e->cb.len;
    if (!allowed(e, K_IMUL, F_IMUL))
        return;
    rex(e, 0, dst, src);          /* REX.R/B */
    if (imm >= -128 && imm <= 127) {
        B(0x6B);                  /* imul r32, r/m32, imm8 */
        modrm(e, 3, dst, src);
        B(imm);                   /* ib */
    } else {
        B(0x69);                  /* imul r32, r/m32, imm32 */
        modrm(e, 3, dst, src);
        put32(e, (uint32_t)imm);  /* id */
    }
    if (e->list) {
        char s[24];
        imm_text(s, sizeof s, imm);
        list_line(e, at, "imul %s, %s, %s", name32[dst], name32[src], s);
    }
}

/* shl/shr dst, cl (count < 0) or dst, count */
static void shift(emitter *e, int k, int dst, int count)
{
    size_t at = e->cb.len;
    if (!allowed(e, k, F_SHIFT))
        return;
    rex(e, 0, 0, dst);            /* REX.B */
    if (count < 0) {
        B(0xD3);                  /* shl/shr r/m32, cl */
        modrm(e, 3, enc[k].digit, dst);
    } else if (count == 1) {
        B(0xD1);                  /* shl/shr r/m32, 1 */
        modrm(e, 3, enc[k].digit, dst);
    } else {
        B(0xC1);                  /* shl/shr r/m32, imm8 */
        modrm(e, 3, enc[k].digit, dst);
        B(count);                 /* ib */
    }
    if (e->list) {
        char s[24];
        imm_text(s, sizeof s, count);
        list_line(e, at, "%s %s, %s", enc[k].name, name32[dst], count < 0 ? "cl" : s);
    }
}

/* push r64 / pop r64 / dec r64 */
static void op_r64(emitter *e, int k, int r)
{
    size_t at = e->cb.len;
    if (!allowed(e, k, F_ONE) || (k != K_PUSH && k != K_POP && k != K_DEC)) {
        e->refused = 1;
        return;
    }
    if (k == K_DEC) {
        rex(e, 1, 0, r);          /* REX.W/B */
        B(0xFF);                  /* dec r/m64 */
        modrm(e, 3, enc[k].digit, r);
    } else {
        rex(e, 0, 0, r);          /* REX.B */
        B(enc[k].mr + LOW3(r));   /* push r64 / pop r64 */
    }
    if (e->list)
        list_line(e, at, "%s %s", enc[k].name, name64[r]);
}

/* jne target (backward, already emitted) */
static void jne_back(emitter *e, size_t target)
{
    size_t at = e->cb.len;
    if (!allowed(e, K_JNE, F_ONE))
        return;
    long rel8 = (long)target - (long)(at + 2);
    if (rel8 >= -128) {
        B(0x75);                  /* jne rel8 */
        B(rel8);
    } else {
        B(0x0F); B(0x85);         /* jne rel32 */
        put32(e, (uint32_t)(int32_t)((long)target - (long)(at + 6)));
    }
    if (e->list) {
        char s[24];
        imm_text(s, sizeof s, (long)target);
        list_line(e, at, "jne %s", s);
    }
}

static void ret(emitter *e)
{
    size_t at = e->cb.len;
    if (!allowed(e, K_RET, F_ONE))
        return;
    B(0xC3);                      /* ret */
    if (e->list)
        list_line(e, at, "ret");
}

/* lea d32, [base + index] (index >= 0) or [base + disp]: the 3-operand add */
static void lea(emitter *e, int d, int base, int index, int32_t disp)
{
    size_t at = e->cb.len;
    if (!allowed(e, K_LEA, F_LEA))
        return;
    if (LOW3(base) == LOW3(RSP) || index == RSP) {  /* would need another SIB form */
        e->refused = 1;
        return;
    }
    /* [rbp]/[r13] has no mod=00 form: those bases take a zero disp8 */
    int mod = disp == 0 && LOW3(base) != LOW3(RBP) ? 0 : disp >= -128 && disp <= 127 ? 1 : 2;
    if (index >= 0) {
        int v = REX_B(d) << 2 | REX_B(index) << 1 | REX_B(base);
        if (v)
            B(0x40 | v);          /* REX.R/X/B */
        B(0x8D);                  /* lea r32, m */
        modrm(e, mod, d, 4);      /* SIB follows */
        B(LOW3(index) << 3 | LOW3(base));  /* SIB: scale 1, index, base */
    } else {
        rex(e, 0, d, base);       /* REX.R/B */
        B(0x8D);                  /* lea r32, m */
        modrm(e, mod, d, base);
    }
    if (mod == 1)
        B(disp);                  /* disp8 */
    else if (mod == 2)
        put32(e, (uint32_t)disp); /* disp32 */
    if (e->list) {
        char m[48], s[24];
        imm_text(s, sizeof s, disp < 0 ? -(long)disp : disp);
        if (index >= 0)
            snprintf(m, sizeof m, "[%s + %s]", name64[base], name64[index]);
        else
            snprintf(m, sizeof m, "[%s %c %s]", name64[base], disp < 0 ? '-' : '+', s);
        list_line(e, at, "lea %s, %s", name32[d], m);
    }
}

/* shlx/shrx d, s, t (BMI2): the 3-operand shift by any register, count & 31 */
static void shiftx(emitter *e, int k, int d, int s, int t)
{
    size_t at = e->cb.len;
    int kx = k == K_SHL ? K_SHLX : K_SHRX;
    if (!allowed(e, kx, F_VEX))
        return;
    B(0xC4);                                  /* 3-byte VEX */
    B((!REX_B(d)) << 7 | 1 << 6 | (!REX_B(s)) << 5 | 0x02);  /* ~R ~X ~B, map 0F38 */
    B((~t & 15) << 3 | enc[kx].digit);        /* W0, ~vvvv = t, L0, pp (66: shlx, F2: shrx) */
    B(0xF7);                                  /* shlx/shrx r32, r/m32, r32 */
    modrm(e, 3, d, s);
    if (e->list)
        list_line(e, at, "%s %s, %s, %s", enc[kx].name, name32[d], name32[s], name32[t]);
}

/* neg d32 */
static void neg(emitter *e, int d)
{
    size_t at = e->cb.len;
    if (!allowed(e, K_NEG, F_ONE))
        return;
    rex(e, 0, 0, d);              /* REX.B */
    B(0xF7);                      /* neg r/m32 */
    modrm(e, 3, enc[K_NEG].digit, d);
    if (e->list)
        list_line(e, at, "neg %s", name32[d]);
}

/* ---- one GP instruction: rd = rs OP x on hardware registers ---- */

static void copy(emitter *e, int d, int s)
{
    if (d != s)
        op_rr(e, K_MOV, 0, d, s);             /* mov d, s */
}

static void zero(emitter *e, int d)
{
    op_rr(e, K_XOR, 0, d, d);                 /* xor d, d: 0, and no dependency */
}

/* Where the result of emit_gp is: in d, or in the register of rs or rt,
 * whose value died there (the caller then swaps the two in its map). */
enum { IN_D = 0, IN_S, IN_T };

/* rd = rs OP x with d, s (and t = x unless is_imm) hardware registers.
 * s_dies / t_dies: the value of rs / rt is not read again (and rs, rt are
 * not rd); the result may then be computed in place, which saves the mov. */
static int emit_gp(emitter *e, int op, int d, int s, int is_imm, int x, int s_dies, int t_dies)
{
    int k = gp_kind[op];
    if (is_imm) {
        int identity = 0;
        switch (op) {
        case OP_MUL:
            if (x == 0) {
                zero(e, d);
                return IN_D;
            }
            if (x != 1) {
                imul_rri(e, d, s, x);         /* imul d, s, x */
                return IN_D;
            }
            identity = 1;
            break;
        case OP_AND:
            if (x == 0) {
                zero(e, d);
                return IN_D;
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
                copy(e, d, s);
                return IN_D;
            }
            return IN_S;                      /* rd is now where rs was */
        }
        int at = d;
        if (d != s && s_dies) {
            at = s;
        } else if (d != s && (op == OP_ADD || op == OP_SUB)) {
            lea(e, d, s, -1, op == OP_SUB ? -x : x);   /* lea d, [s +- x] */
            return IN_D;
        } else {
            copy(e, d, s);
        }
        if (op == OP_SHL || op == OP_SHR)
            shift(e, k, at, x);               /* shl/shr at, x & 31 */
        else
            op_ri(e, k, 0, at, x);            /* op at, x */
        return at == d ? IN_D : IN_S;
    }

    int t = x;
    if ((op == OP_SUB || op == OP_XOR) && s == t) {
        zero(e, d);
        return IN_D;
    }
    if ((op == OP_AND || op == OP_OR) && s == t) {
        if (d == s || !s_dies) {
            copy(e, d, s);
            return IN_D;
        }
        return IN_S;
    }
    if (op == OP_SHL || op == OP_SHR) {
        if (e->bmi2) {
            shiftx(e, k, d, s, t);            /* shlx/shrx d, s, t */
            return IN_D;
        }
        op_rr(e, K_MOV, 0, SCRATCH, t);       /* mov ecx, t (before d changes) */
        int at = d != s && s_dies ? s : d;
        copy(e, at, s);
        shift(e, k, at, -1);                  /* shl/shr at, cl */
        return at == d ? IN_D : IN_S;
    }
    if (op == OP_SUB) {
        if (d == s) {
            op_rr(e, K_SUB, 0, d, t);         /* sub d, t */
        } else if (s_dies) {
            op_rr(e, K_SUB, 0, s, t);         /* sub s, t */
            return IN_S;
        } else if (d == t) {
            neg(e, d);                        /* neg d: -t */
            op_rr(e, K_ADD, 0, d, s);         /* add d, s: s - t */
        } else {
            copy(e, d, s);
            op_rr(e, K_SUB, 0, d, t);         /* sub d, t */
        }
        return IN_D;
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
        lea(e, d, s, t, 0);                   /* lea d, [s + t] */
        return IN_D;
    } else {
        copy(e, d, s);
    }
    if (op == OP_MUL)
        imul_rr(e, at, other);                /* imul at, other */
    else
        op_rr(e, k, 0, at, other);            /* op at, other */
    return where;
}

/* ---- the whole function ---- */

/* Bytes the code of n_words instructions may take, at most: 10 for a GP
 * instruction (mov + op with imm32), 32 each for loads and stores, and the
 * loop around them. */
#define GP_MAX_BYTES 16
#define FRAME_MAX_BYTES 160
static size_t max_code_bytes(size_t n_words) { return FRAME_MAX_BYTES + 64 + n_words * GP_MAX_BYTES; }

/* Which registers must be set before the body: those read before they are
 * written, and outputs that are never written. */
static unsigned live_in(const uint32_t *words, size_t n_words, int n_outputs)
{
    unsigned need = 0, written = 0;
    for (size_t i = 0; i < n_words; i++) {
        uint32_t w = words[i];
        unsigned rs = 1u << CGPS_RS(w);
        unsigned rt = CGPS_IMMFLAG(w) ? 0 : 1u << CGPS_X(w);
        need |= (rs | rt) & ~written;
        written |= 1u << CGPS_RD(w);
    }
    return need | (((1u << n_outputs) - 1) & ~written);
}

/* Bits of the registers whose value is read later (before being written),
 * after each instruction; the outputs are read at the end. */
static void live_after(const uint32_t *words, size_t n_words, int n_outputs, uint8_t *live)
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
}

static void emit_function(emitter *e, const uint32_t *words, size_t n_words, int k, int m)
{
    uint8_t live[CGPS_MAX_WORDS];
    uint8_t map[CGPS_NREGS];      /* GP register -> the hardware register holding it now */
    memcpy(map, gp_hw, sizeof map);
    live_after(words, n_words, m, live);

    op_r64(e, K_PUSH, RBX);                   /* push rbx */
    op_r64(e, K_PUSH, RBP);                   /* push rbp */
    op_r64(e, K_PUSH, COUNT);                 /* push r12 */
    op_rr(e, K_MOV, 1, X_PTR, RDI);           /* mov r10, rdi: x */
    op_rr(e, K_MOV, 1, Y_PTR, RSI);           /* mov r11, rsi: y */
    op_rr(e, K_MOV, 1, COUNT, RDX);           /* mov r12, rdx: n (>= 1) */
    size_t loop = e->cb.len;
    unsigned need = live_in(words, n_words, m);
    for (int i = 0; i < CGPS_NREGS; i++) {
        if (!(need >> i & 1))
            continue;
        if (i < k)
            mov_mem(e, 0, gp_hw[i], X_PTR, 4 * i);   /* mov r_i, [r10 + 4i] */
        else
            zero(e, gp_hw[i]);                     /* xor r_i, r_i */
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
        int where = emit_gp(e, CGPS_OP(w), map[rd], map[rs], is_imm,
                            is_imm ? rt : map[rt], s_dies, t_dies);
        int other = where == IN_S ? rs : where == IN_T ? rt : rd;
        uint8_t tmp = map[rd];
        map[rd] = map[other];
        map[other] = tmp;
    }
    for (int i = 0; i < m; i++)
        mov_mem(e, 1, map[i], Y_PTR, 4 * i);       /* mov [r11 + 4i], r_i */
    op_ri(e, K_ADD, 1, X_PTR, 4 * k);         /* add r10, 4k */
    op_ri(e, K_ADD, 1, Y_PTR, 4 * m);         /* add r11, 4m */
    op_r64(e, K_DEC, COUNT);                  /* dec r12 */
    jne_back(e, loop);                        /* jne loop */
    op_r64(e, K_POP, COUNT);                  /* pop r12 */
    op_r64(e, K_POP, RBP);                    /* pop rbp */
    op_r64(e, K_POP, RBX);                    /* pop rbx */
    ret(e);                                   /* ret */
}

/* ---- CPU features ---- */

static int cpu_bmi2(void)
{
#if defined(__x86_64__)
    unsigned a, b, c, d;
    if (__get_cpuid_count(7, 0, &a, &b, &c, &d))
        return (b & bit_BMI2) != 0;
#endif
    return 0;
}

static int bmi2_mode = -1;  /* -1: use it when the CPU has it */

int cgps_x64_set_bmi2(int mode)
{
    if (mode == 1 && !cpu_bmi2())
        return cgps_fail(CGPS_ERR_UNSUPPORTED, "this CPU has no BMI2 (shlx/shrx)");
    if (mode >= -1 && mode <= 1)
        __atomic_store_n(&bmi2_mode, mode, __ATOMIC_RELAXED);
    else if (mode != 2)
        return cgps_fail(CGPS_ERR_ARG, "mode must be -1, 0, 1 or 2 (query), got %d", mode);
    int m = __atomic_load_n(&bmi2_mode, __ATOMIC_RELAXED);
    return m < 0 ? cpu_bmi2() : m;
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

/* What the program is, kept to emit it again for the listing. */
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

    size_t cap = max_code_bytes(n_words);
    uint8_t *p;
    int rc = cgps_xmem_reserve(cap, &p, &fn->slot);
    if (rc < 0)
        return rc;
    emitter e = {.cb = {.p = p, .cap = cap}, .bmi2 = aux->bmi2};
    emit_function(&e, words, n_words, fn->n_inputs, fn->n_outputs);
    if ((rc = emitter_status(&e)) < 0)
        return rc;
    if ((rc = cgps_xmem_finish(fn->slot, e.cb.len)) < 0)
        return rc;
    fn->entry = p;
    fn->code = p;
    fn->code_size = e.cb.len;
    fn->run = x64_run;
    return CGPS_OK;
}

int cgps_fn_render_listing(cgps_fn *fn)
{
    if (!fn)
        return cgps_fail(CGPS_ERR_ARG, "fn is NULL");
    if (fn->listing.s || fn->target != CGPS_TARGET_SCALAR || !fn->aux)
        return CGPS_OK;  /* already there, or made by another back end */
    const struct x64_aux *aux = fn->aux;
    size_t cap = max_code_bytes(aux->n_words);
    uint8_t *scratch = malloc(cap);
    if (!scratch)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory");
    emitter e = {.cb = {.p = scratch, .cap = cap}, .list = &fn->listing, .bmi2 = aux->bmi2};
    emit_function(&e, aux->words, aux->n_words, fn->n_inputs, fn->n_outputs);
    int rc = emitter_status(&e);
    if (rc == CGPS_OK && fn->listing.oom)
        rc = cgps_fail(CGPS_ERR_NOMEM, "out of memory for the listing");
    if (rc == CGPS_OK && (e.cb.len != fn->code_size || memcmp(scratch, fn->code, e.cb.len)))
        rc = cgps_fail(CGPS_ERR_ARG, "internal error: the listing pass emitted other bytes");
    free(scratch);
    if (rc < 0)
        cgps_text_free(&fn->listing);
    return rc;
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
    uint8_t tmp[64];
    emitter e = {.cb = {.p = tmp, .cap = sizeof tmp}, .bmi2 = cgps_x64_set_bmi2(2)};
    emit_gp(&e, op, hw_rd, hw_rs, is_imm, x, 0, 0);  /* as when rs and rt live on */
    int rc = emitter_status(&e);
    if (rc < 0)
        return rc;
    if (e.cb.len > cap)
        return cgps_fail(CGPS_ERR_CODE_SPACE, "%zu bytes do not fit in %zu", e.cb.len, cap);
    memcpy(buf, tmp, e.cb.len);
    return (int)e.cb.len;
}
