/* simd_emit.c: the "simd" back end, AVX2 (ymm, 8 lanes) and AVX-512 (zmm,
 * 16 lanes) machine code for a program, VEX / EVEX encoded here.
 *
 * The generated kernel is `void kernel(const int32_t *xs, int32_t *ys,
 * size_t n_groups)` (System V: rdi, rsi, rdx).  A group is NBLOCKS
 * independent blocks of LANES cases; block b keeps GP register r in vector
 * register b*8 + r, and every GP instruction is emitted once per block, side
 * by side, so that the out-of-order core always has independent work (one
 * block alone is a chain of dependent instructions).  AVX2 has 16 ymm: 2
 * blocks x 8 registers, no spare (a shift by a register whose rd is rs
 * borrows one through the red zone); AVX-512 has 32 zmm: 4 blocks, no
 * spare either (3 blocks and a spare reached 82 % of the limit on
 * intron-free programs of 256 instructions, 4 blocks 88 %: vpmulld's 10
 * cycles of latency need the extra chains more than shifts need a spare).
 *
 * xs and ys are column-major per block of LANES cases ([block][reg][lane]);
 * the runner (simd_run) transposes from and to cgps_run's row-major layout in
 * chunks that stay in L1, and pads the last group, so the kernel never reads
 * or writes outside the caller's arrays.
 *
 * Immediates come from a constant pool placed after the code (AVX2: a
 * 32-byte vector per constant; AVX-512: one dword, read with the embedded
 * broadcast {1to16}), addressed rip-relative.  Shifts by a register mask
 * the count with 31 first: vpsllvd/vpsrlvd give 0 for counts >= 32, the
 * machine wants x & 31.
 *
 * Code is emitted twice: a sizing pass (the rip displacements need the
 * pool's offset), then the final pass.  When that pass makes a listing (the
 * listing on request, emit-only code, the ceiling kernel), every
 * instruction's mnemonic is checked against the whitelist (data, which the
 * tests read) and its Intel-syntax line, in capstone's spelling, goes to the
 * listing; a compile makes neither.
 * Vector instructions share one encoder, vinsn(), for VEX and EVEX.
 */
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "internal.h"
#include "x86_regs.h"

/* ---- the instructions this file may ever emit ---- */
static const char *const WHITELIST_AVX2[] = {
    "vmovdqu", "vpxor", "vpaddd", "vpsubd", "vpmulld", "vpslld", "vpsrld",
    "vpsllvd", "vpsrlvd", "vpor", "vpand", "add", "dec", "jne", "vzeroupper", "ret", NULL};
static const char *const WHITELIST_AVX512[] = {
    "vmovdqu32", "vpxord", "vpaddd", "vpsubd", "vpmulld", "vpslld", "vpsrld",
    "vpsllvd", "vpsrlvd", "vpord", "vpandd", "add", "dec", "jne", "vzeroupper", "ret", NULL};

/* ---- hardware numbers (GP registers: x86_regs.h) ---- */
enum { MAP_0F = 1, MAP_0F38 = 2 };          /* VEX.mmmmm / EVEX.mm */
enum { PP_NONE = 0, PP_66 = 1, PP_F3 = 2 }; /* implied prefix */

/* ---- encodings as data ---- */
typedef struct {
    const char *avx2, *avx512;   /* mnemonics */
    uint8_t map, opcode;         /* all are 66-prefixed, W0 */
} vop;

/* The register (and memory) form `op d, s, x` of each GP operator.  Shifts
 * here are the per-lane variable shifts; by an immediate see SHIFT_IMM. */
static const vop GP_OPS[8] = {
    [OP_ADD] = {"vpaddd", "vpaddd", MAP_0F, 0xFE},
    [OP_SUB] = {"vpsubd", "vpsubd", MAP_0F, 0xFA},
    [OP_MUL] = {"vpmulld", "vpmulld", MAP_0F38, 0x40},
    [OP_SHL] = {"vpsllvd", "vpsllvd", MAP_0F38, 0x47},
    [OP_SHR] = {"vpsrlvd", "vpsrlvd", MAP_0F38, 0x45},
    [OP_XOR] = {"vpxor", "vpxord", MAP_0F, 0xEF},
    [OP_OR] = {"vpor", "vpord", MAP_0F, 0xEB},
    [OP_AND] = {"vpand", "vpandd", MAP_0F, 0xDB},
};
/* Shifts by an immediate: 66 0F 72 /digit ib, destination in vvvv. */
static const struct { const char *name; uint8_t digit; } SHIFT_IMM[2] = {
    {"vpslld", 6}, /* OP_SHL */
    {"vpsrld", 2}, /* OP_SHR */
};
static const struct { const char *avx2, *avx512; uint8_t load, store; } MOVDQU = {
    "vmovdqu", "vmovdqu32", 0x6F, 0x7F}; /* F3 0F 6F /r, F3 0F 7F /r */

/* ---- shape of the code per target ---- */
typedef struct {
    int lanes;     /* int32 lanes per vector */
    int vbytes;    /* bytes per vector */
    int nblocks;   /* independent blocks interleaved */
    int nvregs;    /* vector registers */
    int evex;      /* AVX-512 encoding */
    int pool_entry;/* bytes per constant in the pool */
    const char *const *whitelist;
} simd_shape;

static const simd_shape SHAPES[3] = {
    [CGPS_TARGET_AVX2] = {8, 32, 2, 16, 0, 32, WHITELIST_AVX2},
    [CGPS_TARGET_AVX512] = {16, 64, 4, 32, 1, 4, WHITELIST_AVX512},
};

/* ---- the emitter ---- */
#define POOL_MAX (CGPS_MAX_WORDS + 1)   /* every immediate distinct, plus the mask 31 */
#define POOL_HASH 1024

/* A rip displacement to patch: its disp32 at `at`, the instruction ending at
 * `end`, reading pool entry `idx`. */
typedef struct {
    uint32_t at, end, idx;
} fixup;
#define FIX_MAX (4 * CGPS_MAX_WORDS)   /* a pool operand per GP instruction and block */

typedef struct {
    const simd_shape *sh;
    cgps_codebuf cb;
    cgps_text *lst;          /* NULL in the sizing pass */
    size_t pool_at;          /* offset of the pool from the start of the code */
    uint32_t pool[POOL_MAX];
    int npool;
    int16_t hash[POOL_HASH]; /* value -> pool index + 1 */
    const char *approved[32];/* mnemonics already found in the whitelist (by address) */
    int n_approved;
    int err;
    int nfix;                /* rip-relative operands to patch once the pool's place is known */
    fixup fix[FIX_MAX];
} emitter;

static int pool_index(emitter *e, uint32_t v)
{
    unsigned h = (v * 2654435761u) >> 22;   /* 10 bits */
    for (;; h = (h + 1) & (POOL_HASH - 1)) {
        if (!e->hash[h]) {
            if (e->npool >= POOL_MAX) {
                e->err = cgps_fail(CGPS_ERR_CODE_SPACE, "constant pool full");
                return 0;
            }
            e->pool[e->npool] = v;
            e->hash[h] = (int16_t)(++e->npool);
            return e->npool - 1;
        }
        if (e->pool[e->hash[h] - 1] == v)
            return e->hash[h] - 1;
    }
}

/* ---- listing text: built by hand, not printf (a compile makes ~1500 lines,
 * and vsnprintf took a millisecond of them); only in the listing pass ---- */
typedef struct {
    char s[128];
    size_t n;
} tline;

static void t_str(tline *t, const char *str)
{
    size_t n = strlen(str), room = sizeof t->s - 1 - t->n;
    n = n < room ? n : room;
    memcpy(t->s + t->n, str, n);
    t->n += n;
}

/* capstone's number spelling: decimal below 10, hex (0x..) from 10. */
static void t_num(tline *t, long v)
{
    char buf[24];
    int n = 0;
    unsigned long u = v < 0 ? (unsigned long)-v : (unsigned long)v;
    if (v < 0)
        t_str(t, "-");
    if (u < 10) {
        buf[n++] = (char)('0' + u);
    } else {
        do {
            buf[n++] = "0123456789abcdef"[u & 15];
            u >>= 4;
        } while (u);
        buf[n++] = 'x';
        buf[n++] = '0';
    }
    while (n && t->n < sizeof t->s - 1)
        t->s[t->n++] = buf[--n];
}

static void t_vreg(tline *t, const emitter *e, int r)
{
    char name[4] = {(char)('0' + r / 10), (char)('0' + r % 10), 0, 0};
    t_str(t, e->sh->evex ? "zmm" : "ymm");
    t_str(t, r < 10 ? name + 1 : name);   /* register numbers are decimal */
}


/* A vector operand in ModRM.rm: a register, or memory. */
typedef struct {
    int kind;       /* RM_REG, RM_RIP (a pool constant), RM_BASE (base + disp) */
    int reg;        /* RM_REG: the vector register; RM_BASE: the base GP register */
    int32_t disp;   /* RM_BASE: displacement; RM_RIP: pool index */
    int bcst;       /* EVEX {1to16} of a dword */
} rmop;
enum { RM_REG, RM_RIP, RM_BASE };

static rmop R(int r) { return (rmop){RM_REG, r, 0, 0}; }

static void t_rm(tline *t, const emitter *e, const rmop *rm, long ripdisp)
{
    if (rm->kind == RM_REG) {
        t_vreg(t, e, rm->reg);
        return;
    }
    t_str(t, rm->bcst ? "dword ptr [" : e->sh->evex ? "zmmword ptr [" : "ymmword ptr [");
    long d = rm->kind == RM_RIP ? ripdisp : rm->disp;
    t_str(t, rm->kind == RM_RIP ? "rip" : X86_NAME64[rm->reg]);
    if (d) {
        t_str(t, d < 0 ? " - " : " + ");
        t_num(t, d < 0 ? -d : d);
    }
    t_str(t, "]");
    if (rm->bcst)
        t_str(t, "{1to16}");
}

static void check_whitelist(emitter *e, const char *mn)
{
    for (int i = 0; i < e->n_approved; i++)   /* the same literal: checked already */
        if (e->approved[i] == mn)
            return;
    for (const char *const *w = e->sh->whitelist; *w; w++)
        if (!strcmp(*w, mn)) {
            if (e->n_approved < 32)
                e->approved[e->n_approved++] = mn;
            return;
        }
    if (!e->err)
        e->err = cgps_fail(CGPS_ERR_WHITELIST, "the emitter refused '%s'", mn);
}

/* The listing line "offset<TAB>mnemonic operands" of the instruction at `at`. */
static void list(emitter *e, size_t at, const char *mn, const tline *ops)
{
    tline t; t.n = 0;   /* (not = {0}: no memset of the line) */
    char buf[24];
    int n = 0;
    do {
        buf[n++] = "0123456789abcdef"[at & 15];
        at >>= 4;
    } while (at);
    while (n)
        t.s[t.n++] = buf[--n];
    t_str(&t, "\t");
    t_str(&t, mn);
    if (ops && ops->n) {
        t_str(&t, " ");
        memcpy(t.s + t.n, ops->s, ops->n < sizeof t.s - 1 - t.n ? ops->n : sizeof t.s - 1 - t.n);
        t.n += ops->n < sizeof t.s - 1 - t.n ? ops->n : sizeof t.s - 1 - t.n;
    }
    t.s[t.n++] = '\n';
    cgps_text_append(e->lst, t.s, t.n);
}

/* The listing half of vinsn (only in a listing pass; kept out of line). */
static void __attribute__((noinline, cold))
vinsn_list(emitter *e, size_t at, const char *mn, rmop rm, int imm8, long ripdisp,
           const char *form, const int *vals)
{
    check_whitelist(e, mn);
    tline t; t.n = 0;   /* (not = {0}: no memset of the line) */
    for (const char *f = form; *f; f++) {
        if (f != form)
            t_str(&t, ", ");
        if (*f == 'v')
            t_vreg(&t, e, *vals++);
        else if (*f == 'm')
            t_rm(&t, e, &rm, ripdisp);
        else
            t_num(&t, imm8);
    }
    list(e, at, mn, &t);
}

/* Emit one VEX- or EVEX-encoded instruction:
 *   opcode in `map` with implied prefix `pp`, ModRM.reg = `reg` (a register or
 *   an opcode /digit), vvvv = `vvvv` (-1: unused, 1111b), ModRM.rm = `rm`,
 *   then an imm8 when imm8 >= 0.
 * `form` spells the operands for the listing, Intel order: 'v' the next of
 * `vals` as a vector register, 'm' the rm operand, 'i' the imm8. */
static inline __attribute__((always_inline)) void
vinsn(emitter *e, const char *mn, int map, int pp, uint8_t opcode, int reg, int vvvv, rmop rm,
      int imm8, const char *form, const int *vals)
{
    cgps_codebuf *cb = &e->cb;
    size_t at = cb->len;
    /* One bound check per instruction (at most 15 bytes), then bytes through
     * a local cursor that stays in a register. */
    if (cb->overflow || cb->cap - cb->len < 16) {
        cb->overflow = 1;
        return;
    }
    const int evex = e->sh->evex, vbytes = e->sh->vbytes;
    uint8_t *const q0 = cb->p + at;
    uint8_t *q = q0;
    int rmreg = rm.kind == RM_REG ? rm.reg : rm.kind == RM_BASE ? rm.reg : 0;
    int v = vvvv < 0 ? 0 : vvvv;
    if (!evex) {
        uint8_t r_ = !(reg & 8), b_ = !(rmreg & 8), vv = (uint8_t)(~v & 15);
        if (map == MAP_0F && b_) {
            *q++ = 0xC5;                                                   /* VEX, 2 bytes */
            *q++ = (uint8_t)(r_ << 7 | vv << 3 | 1 << 2 | pp);             /* R vvvv L=1 pp */
        } else {
            *q++ = 0xC4;                                                   /* VEX, 3 bytes */
            *q++ = (uint8_t)(r_ << 7 | 1 << 6 | b_ << 5 | map);            /* R X B mmmmm */
            *q++ = (uint8_t)(0 << 7 | vv << 3 | 1 << 2 | pp);              /* W=0 vvvv L=1 pp */
        }
    } else {
        /* EVEX: 62, then R X B R' 0 0 m m; W vvvv 1 pp; z L'L b V' aaa. */
        uint8_t r_ = !(reg & 8), rr_ = !(reg & 16);
        uint8_t b_ = !(rmreg & 8);
        uint8_t x_ = rm.kind == RM_REG ? !(rmreg & 16) : 1;   /* X extends a register rm */
        uint8_t vv = (uint8_t)(~v & 15), vh_ = !(v & 16);
        *q++ = 0x62;                                                         /* EVEX */
        *q++ = (uint8_t)(r_ << 7 | x_ << 6 | b_ << 5 | rr_ << 4 | map);      /* R X B R' mm */
        *q++ = (uint8_t)(0 << 7 | vv << 3 | 1 << 2 | pp);                    /* W=0 vvvv 1 pp */
        *q++ = (uint8_t)(0 << 7 | 2 << 5 | (rm.bcst ? 1 : 0) << 4 | vh_ << 3 | 0); /* z L'L=512 b V' k0 */
    }
    *q++ = opcode;
    long ripdisp = 0;
    if (rm.kind == RM_REG) {
        *q++ = (uint8_t)(0xC0 | (reg & 7) << 3 | (rm.reg & 7));              /* mod=11 */
    } else if (rm.kind == RM_RIP) {
        *q++ = (uint8_t)(0x05 | (reg & 7) << 3);                             /* mod=00 rm=101 */
        size_t end = at + (size_t)(q - q0) + 4 + (imm8 >= 0);
        if (e->pool_at) {
            ripdisp = (long)(e->pool_at + (size_t)rm.disp * (size_t)e->sh->pool_entry) - (long)end;
        } else if (e->nfix < FIX_MAX) {   /* the pool's place is not known yet: patch later */
            e->fix[e->nfix++] = (fixup){(uint32_t)(at + (size_t)(q - q0)), (uint32_t)end,
                                        (uint32_t)rm.disp};
        } else {
            e->err = cgps_fail(CGPS_ERR_CODE_SPACE, "too many constant references");
        }
        uint32_t d32 = (uint32_t)ripdisp;
        memcpy(q, &d32, 4);                                                  /* disp32 */
        q += 4;
    } else {
        /* base + disp; EVEX scales a disp8 by the vector size (no broadcast here) */
        int n = evex ? vbytes : 1;
        int sib = (rm.reg & 7) == RSP;
        if (rm.disp == 0 && (rm.reg & 7) != 5) {
            *q++ = (uint8_t)(0x00 | (reg & 7) << 3 | (rm.reg & 7));            /* mod=00 */
            if (sib) *q++ = 0x24;                                             /* SIB: [rsp] */
        } else if (rm.disp % n == 0 && rm.disp / n >= -128 && rm.disp / n <= 127) {
            *q++ = (uint8_t)(0x40 | (reg & 7) << 3 | (rm.reg & 7));            /* mod=01 */
            if (sib) *q++ = 0x24;                                             /* SIB: [rsp] */
            *q++ = (uint8_t)(int8_t)(rm.disp / n);                            /* disp8 (*N) */
        } else {
            *q++ = (uint8_t)(0x80 | (reg & 7) << 3 | (rm.reg & 7));            /* mod=10 */
            if (sib) *q++ = 0x24;                                             /* SIB: [rsp] */
            uint32_t d32 = (uint32_t)rm.disp;
            memcpy(q, &d32, 4);                                               /* disp32 */
            q += 4;
        }
    }
    if (imm8 >= 0)
        *q++ = (uint8_t)imm8;                                                /* ib */
    cb->len = at + (size_t)(q - q0);
    if (__builtin_expect(e->lst != NULL, 0))
        vinsn_list(e, at, mn, rm, imm8, ripdisp, form, vals);
}

/* ---- instructions in the vocabulary of the back end ---- */

static const char *mn(const emitter *e, const char *avx2, const char *avx512)
{
    return e->sh->evex ? avx512 : avx2;
}

/* op d, s, rm  (three-operand form: d in ModRM.reg, s in vvvv) */
static inline __attribute__((always_inline)) void v3(emitter *e, const vop *op, int d, int s, rmop rm)
{
    vinsn(e, mn(e, op->avx2, op->avx512), op->map, PP_66, op->opcode, d, s, rm, -1, "vvm",
          (const int[]){d, s});
}

/* vpslld/vpsrld d, s, imm8 */
static inline __attribute__((always_inline)) void vshift_imm(emitter *e, int which, int d, int s, int count)
{
    vinsn(e, SHIFT_IMM[which].name, MAP_0F, PP_66, 0x72, SHIFT_IMM[which].digit, d, R(s),
          count, "vmi", (const int[]){d});
}

/* vmovdqu(32) v, [base + disp] */
static void vload(emitter *e, int v, int base, int32_t disp)
{
    vinsn(e, mn(e, MOVDQU.avx2, MOVDQU.avx512), MAP_0F, PP_F3, MOVDQU.load, v, -1,
          (rmop){RM_BASE, base, disp, 0}, -1, "vm", (const int[]){v});
}

/* vmovdqu(32) [base + disp], v */
static void vstore(emitter *e, int base, int32_t disp, int v)
{
    vinsn(e, mn(e, MOVDQU.avx2, MOVDQU.avx512), MAP_0F, PP_F3, MOVDQU.store, v, -1,
          (rmop){RM_BASE, base, disp, 0}, -1, "mv", (const int[]){v});
}

/* vpxor(d) v, v, v: zero (a zeroing idiom, no execution unit) */
static void vzero(emitter *e, int v)
{
    v3(e, &GP_OPS[OP_XOR], v, v, R(v));
}

/* A pool constant as an rm operand. */
static inline rmop K(emitter *e, uint32_t v)
{
    return (rmop){RM_RIP, 0, pool_index(e, v), e->sh->evex};
}

/* add r64, imm (REX.W 83 /0 ib or REX.W 81 /0 id) */
static void add_imm(emitter *e, int r, int32_t imm)
{
    size_t at = e->cb.len;
    if (imm >= -128 && imm <= 127) {
        cgps_cb_byte(&e->cb, 0x48);                          /* REX.W */
        cgps_cb_byte(&e->cb, 0x83);                          /* add r/m64, imm8 */
        cgps_cb_byte(&e->cb, (uint8_t)(0xC0 | r));           /* ModRM /0 */
        cgps_cb_byte(&e->cb, (uint8_t)(int8_t)imm);          /* ib */
    } else {
        cgps_cb_byte(&e->cb, 0x48);                          /* REX.W */
        cgps_cb_byte(&e->cb, 0x81);                          /* add r/m64, imm32 */
        cgps_cb_byte(&e->cb, (uint8_t)(0xC0 | r));           /* ModRM /0 */
        cgps_cb_u32(&e->cb, (uint32_t)imm);                  /* id */
    }
    if (e->lst) {
        check_whitelist(e, "add");
        tline t; t.n = 0;   /* (not = {0}: no memset of the line) */
        t_str(&t, X86_NAME64[r]);
        t_str(&t, ", ");
        t_num(&t, imm);
        list(e, at, "add", &t);
    }
}

/* dec r64 (REX.W FF /1) */
static void dec_r64(emitter *e, int r)
{
    size_t at = e->cb.len;
    cgps_cb_byte(&e->cb, 0x48);                              /* REX.W */
    cgps_cb_byte(&e->cb, 0xFF);                              /* dec r/m64: FF /1 */
    cgps_cb_byte(&e->cb, (uint8_t)(0xC8 | r));               /* ModRM /1 */
    if (e->lst) {
        check_whitelist(e, "dec");
        tline t; t.n = 0;   /* (not = {0}: no memset of the line) */
        t_str(&t, X86_NAME64[r]);
        list(e, at, "dec", &t);
    }
}

/* jne back to `target` (75 rel8 or 0F 85 rel32) */
static void jne_back(emitter *e, size_t target)
{
    size_t at = e->cb.len;
    long rel8 = (long)target - (long)(at + 2);
    if (rel8 >= -128) {
        cgps_cb_byte(&e->cb, 0x75);                          /* jne rel8 */
        cgps_cb_byte(&e->cb, (uint8_t)(int8_t)rel8);
    } else {
        cgps_cb_byte(&e->cb, 0x0F);                          /* jne rel32: 0F 85 */
        cgps_cb_byte(&e->cb, 0x85);
        cgps_cb_u32(&e->cb, (uint32_t)(int32_t)((long)target - (long)(at + 6)));
    }
    if (e->lst) {
        check_whitelist(e, "jne");
        tline t; t.n = 0;   /* (not = {0}: no memset of the line) */
        t_num(&t, (long)target);
        list(e, at, "jne", &t);
    }
}

static void epilogue(emitter *e)
{
    size_t at = e->cb.len;
    cgps_cb_bytes(&e->cb, (const uint8_t[]){0xC5, 0xF8, 0x77}, 3);   /* vzeroupper */
    if (e->lst) {
        check_whitelist(e, "vzeroupper");
        list(e, at, "vzeroupper", NULL);
    }
    at = e->cb.len;
    cgps_cb_byte(&e->cb, 0xC3);                                      /* ret */
    if (e->lst) {
        check_whitelist(e, "ret");
        list(e, at, "ret", NULL);
    }
}

/* ---- one GP instruction for one block ---- */

/* Registers of block b: GP register r lives in vector register b*8 + r. */
#define VR(b, r) ((b) * CGPS_NREGS + (r))

static inline __attribute__((always_inline)) void gp_insn(emitter *e, uint32_t w, int blk)
{
    int op = CGPS_OP(w), rd = CGPS_RD(w), rs = CGPS_RS(w), x = CGPS_X(w);
    int d = VR(blk, rd), s = VR(blk, rs);
    if (CGPS_IMMFLAG(w)) {
        if (op == OP_SHL || op == OP_SHR)
            vshift_imm(e, op == OP_SHR, d, s, x & 31);   /* vpslld/vpsrld d, s, x & 31 */
        else
            v3(e, &GP_OPS[op], d, s, K(e, (uint32_t)x)); /* op d, s, [rip + pool(x)] */
        return;
    }
    int t = VR(blk, x);
    if (op != OP_SHL && op != OP_SHR) {
        v3(e, &GP_OPS[op], d, s, R(t));                  /* op d, s, t */
        return;
    }
    /* by a register: count = rt & 31 first (vpsllvd gives 0 for >= 32) */
    const vop *and_ = &GP_OPS[OP_AND];
    int spare = e->sh->nblocks * CGPS_NREGS;
    if (spare < e->sh->nvregs) {                 /* a free vector register */
        v3(e, and_, spare, t, K(e, 31));                 /* vpand(d) spare, t, [rip + pool(31)] */
        v3(e, &GP_OPS[op], d, s, R(spare));              /* vpsllvd/vpsrlvd d, s, spare */
    } else if (rd != rs) {                       /* rd is free until written */
        v3(e, and_, d, t, K(e, 31));                     /* vpand d, t, [rip + pool(31)] */
        v3(e, &GP_OPS[op], d, s, R(d));                  /* vpsllvd/vpsrlvd d, s, d */
    } else {                                     /* borrow a register via the red zone */
        int victim = VR(blk, (rd + 1) % 8 == x ? (rd + 2) % 8 : (rd + 1) % 8);
        int32_t slot = -e->sh->vbytes;           /* leaf function: [rsp - 64..0) is ours */
        vstore(e, RSP, slot, victim);                    /* vmovdqu [rsp - VL], victim */
        v3(e, and_, victim, t, K(e, 31));                /* vpand victim, t, [rip + pool(31)] */
        v3(e, &GP_OPS[op], d, s, R(victim));             /* vpsllvd/vpsrlvd d, s, victim */
        vload(e, victim, RSP, slot);                     /* vmovdqu victim, [rsp - VL] */
    }
}

/* ---- the kernel ---- */

static void emit_kernel(emitter *e, const uint32_t *words, size_t n_words, int k, int m)
{
    const int nb = e->sh->nblocks, vb = e->sh->vbytes;
    size_t top = e->cb.len;
    for (int b = 0; b < nb; b++)
        for (int r = 0; r < CGPS_NREGS; r++) {
            if (r < k) {
                vload(e, VR(b, r), RDI, (b * k + r) * vb);   /* vmovdqu v, [rdi + ..] */
            } else {
                vzero(e, VR(b, r));                          /* vpxor v, v, v */
            }
        }
    for (size_t i = 0; i < n_words; i++)
        for (int b = 0; b < nb; b++)
            gp_insn(e, words[i], b);
    for (int b = 0; b < nb; b++)
        for (int r = 0; r < m; r++)
            vstore(e, RSI, (b * m + r) * vb, VR(b, r));      /* vmovdqu [rsi + ..], v */
    add_imm(e, RDI, nb * k * vb);                            /* add rdi, group in */
    add_imm(e, RSI, nb * m * vb);                            /* add rsi, group out */
    dec_r64(e, RDX);                                         /* dec rdx */
    jne_back(e, top);                                        /* jne top */
    epilogue(e);                                             /* vzeroupper; ret */
}

/* An upper bound of the kernel's bytes (the spill path is 4 instructions of
 * at most 11 bytes; loads, stores, zeroing 11; the loop tail 21). */
static size_t code_bound(const simd_shape *sh, size_t n_words)
{
    return (size_t)sh->nblocks * (n_words * 44 + 2 * CGPS_NREGS * 12) + 64;
}

/* ... and of the whole image: code, padding to the pool's cache line, the
 * fullest pool. */
static size_t image_bound(const simd_shape *sh, size_t n_words)
{
    return code_bound(sh, n_words) + 64 + POOL_MAX * (size_t)sh->pool_entry;
}

/* Emit body into buf: code, int3 padding to a cache line, the constant pool.
 * rip displacements need the pool's offset, which needs the code's size:
 * a compile emits once and patches them (fixups); with a listing (whose
 * text spells the displacements) the code is emitted twice, the first pass
 * sizing it, and both ways give the same bytes. */
typedef void (*body_fn)(emitter *e, const void *arg);

static int emit_two_pass(const simd_shape *sh, uint8_t *buf, size_t cap, body_fn body,
                         const void *arg, cgps_text *lst, size_t *code_len, size_t *total)
{
    emitter *e = malloc(sizeof *e);
    if (!e)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory");
    int rc = CGPS_OK;
    size_t len = 0, pool_at = 0;
    for (int pass = 0; pass < (lst ? 2 : 1); pass++) {
        /* only what a pass reads starts at zero (not the fixup table) */
        memset(e, 0, offsetof(emitter, fix));
        e->sh = sh;
        e->cb = (cgps_codebuf){buf, 0, cap, 0};
        e->lst = pass ? lst : NULL;
        e->pool_at = pool_at;
        body(e, arg);
        if (e->err) { rc = e->err; break; }
        if (e->cb.overflow) { rc = cgps_fail(CGPS_ERR_CODE_SPACE, "the code buffer would overflow"); break; }
        if (pass && e->cb.len != len) { rc = cgps_fail(CGPS_ERR_CODE_SPACE, "code size changed"); break; }
        len = e->cb.len;
        pool_at = (len + 63) & ~(size_t)63;
        if (!pool_at)
            pool_at = 64;   /* (never: there is always code) */
        if (pass == 0)
            for (int i = 0; i < e->nfix; i++) {   /* the one pass of a compile: patch */
                const fixup *f = &e->fix[i];
                uint32_t d32 = (uint32_t)((long)(pool_at + (size_t)f->idx * (size_t)sh->pool_entry)
                                          - (long)f->end);
                memcpy(buf + f->at, &d32, 4);
            }
        if (pass == (lst ? 1 : 0)) {
            size_t end = pool_at + (size_t)e->npool * (size_t)sh->pool_entry;
            if (end > cap) {
                rc = cgps_fail(CGPS_ERR_CODE_SPACE, "the code buffer would overflow");
                break;
            }
            memset(buf + len, 0xCC, pool_at - len);             /* int3 padding */
            for (int i = 0; i < e->npool; i++)
                for (int j = 0; j < sh->pool_entry / 4; j++)
                    memcpy(buf + pool_at + (size_t)(i * sh->pool_entry + 4 * j), &e->pool[i], 4);
            *code_len = len;
            *total = end;
        }
    }
    free(e);
    return rc;
}

struct kernel_args {
    const uint32_t *words;
    size_t n_words;
    int k, m;
};

static void kernel_body(emitter *e, const void *arg)
{
    const struct kernel_args *a = arg;
    emit_kernel(e, a->words, a->n_words, a->k, a->m);
}

/* ---- the runner: row-major cases <-> column-major blocks ---- */

/* The caller's arrays may be unaligned (numpy views at any byte offset):
 * read and write them through a type that says so, never as uint32_t *. */
typedef uint32_t u32_any __attribute__((aligned(1)));

typedef void (*simd_kernel)(const int32_t *xs, int32_t *ys, size_t n_groups);

/* Cases per chunk of scratch: 512 cases x 8 registers x 4 bytes = 16 KiB in
 * and as much out, in L1 while the kernel runs. */
#define CHUNK_CASES 512

/* dst[(c / L) * K * L + r * L + c % L] = src[c * K + r] for whole blocks of
 * L cases, and back.  With SSE2 (every x86-64) in 4 x 4 tiles: 4 loads, 8
 * unpacks, 4 stores per 16 values instead of 16 scalar loads and stores.  A
 * tile's row of 4 may pass the end of a row of K < 4g+4 values into the
 * rows after it: inside the block that is harmless (a store there is
 * overwritten later, in order), and the rows that would pass the end of the
 * block go through a small buffer, so no byte outside the caller's arrays
 * is touched.  Compiled per (L, K) so every bound is a constant. */
#if defined(__SSE2__)
#include <emmintrin.h>

static inline __attribute__((always_inline)) void tr4(__m128i *a)
{
    __m128i t0 = _mm_unpacklo_epi32(a[0], a[1]), t1 = _mm_unpackhi_epi32(a[0], a[1]);
    __m128i t2 = _mm_unpacklo_epi32(a[2], a[3]), t3 = _mm_unpackhi_epi32(a[2], a[3]);
    a[0] = _mm_unpacklo_epi64(t0, t2);
    a[1] = _mm_unpackhi_epi64(t0, t2);
    a[2] = _mm_unpacklo_epi64(t1, t3);
    a[3] = _mm_unpackhi_epi64(t1, t3);
}

static inline __attribute__((always_inline)) void
tin_tiles(const u32_any *src, uint32_t *dst, size_t nblk, const int L, const int K)
{
    for (size_t blk = 0; blk < nblk; blk++, src += L * K, dst += L * K) {
        _Pragma("GCC unroll 4") for (int t = 0; t < L / 4; t++) {
            /* descending g: a partial group's spill into the next row lands
             * before that row's own group 0 is written */
            _Pragma("GCC unroll 2") for (int g = (K - 1) / 4; g >= 0; g--) {
                __m128i a[4];
                for (int i = 0; i < 4; i++) {
                    const u32_any *p = src + (4 * t + i) * K + 4 * g;
                    if ((4 * t + i) * K + 4 * g + 4 > L * K) {   /* would pass the block */
                        uint32_t tmp[4] = {0, 0, 0, 0};
                        memcpy(tmp, p, (size_t)(K - 4 * g) * 4);
                        a[i] = _mm_loadu_si128((const __m128i *)tmp);
                    } else {
                        a[i] = _mm_loadu_si128((const __m128i *)p);
                    }
                }
                tr4(a);
                for (int j = 0; j < 4; j++)
                    if (4 * g + j < K)
                        _mm_storeu_si128((__m128i *)(dst + (4 * g + j) * L + 4 * t), a[j]);
            }
        }
    }
}

static inline __attribute__((always_inline)) void
tout_tiles(const uint32_t *src, u32_any *dst, size_t nblk, const int L, const int K)
{
    for (size_t blk = 0; blk < nblk; blk++, src += L * K, dst += L * K) {
        _Pragma("GCC unroll 4") for (int t = 0; t < L / 4; t++) {
            _Pragma("GCC unroll 2") for (int g = (K - 1) / 4; g >= 0; g--) {
                __m128i a[4];
                for (int j = 0; j < 4; j++)
                    a[j] = 4 * g + j < K
                        ? _mm_loadu_si128((const __m128i *)(src + (4 * g + j) * L + 4 * t))
                        : _mm_setzero_si128();
                tr4(a);
                for (int i = 0; i < 4; i++) {
                    u32_any *p = dst + (4 * t + i) * K + 4 * g;
                    if ((4 * t + i) * K + 4 * g + 4 > L * K) {   /* would pass the block */
                        uint32_t tmp[4];
                        _mm_storeu_si128((__m128i *)tmp, a[i]);
                        memcpy(p, tmp, (size_t)(K - 4 * g) * 4);
                    } else {
                        _mm_storeu_si128((__m128i *)p, a[i]);
                    }
                }
            }
        }
    }
}

#define TRANSPOSE(L, K)                                                                  \
    static void tin_##L##_##K(const u32_any *src, uint32_t *dst, size_t nblk)           \
    { tin_tiles(src, dst, nblk, L, K); }                                                 \
    static void tout_##L##_##K(const uint32_t *src, u32_any *dst, size_t nblk)          \
    { tout_tiles(src, dst, nblk, L, K); }
#else
#define TRANSPOSE(L, K)                                                                  \
    static void tin_##L##_##K(const u32_any *src, uint32_t *dst, size_t nblk)           \
    {                                                                                    \
        for (size_t blk = 0; blk < nblk; blk++, src += L * K, dst += L * K)              \
            for (int l = 0; l < L; l++)                                                  \
                for (int r = 0; r < K; r++)                                              \
                    dst[r * L + l] = src[l * K + r];                                     \
    }                                                                                    \
    static void tout_##L##_##K(const uint32_t *src, u32_any *dst, size_t nblk)          \
    {                                                                                    \
        for (size_t blk = 0; blk < nblk; blk++, src += L * K, dst += L * K)              \
            for (int l = 0; l < L; l++)                                                  \
                for (int r = 0; r < K; r++)                                              \
                    dst[l * K + r] = src[r * L + l];                                     \
    }
#endif
#define TRANSPOSES(L) TRANSPOSE(L, 1) TRANSPOSE(L, 2) TRANSPOSE(L, 3) TRANSPOSE(L, 4) \
    TRANSPOSE(L, 5) TRANSPOSE(L, 6) TRANSPOSE(L, 7) TRANSPOSE(L, 8)
TRANSPOSES(8)
TRANSPOSES(16)

typedef void (*tin_fn)(const u32_any *src, uint32_t *dst, size_t nblk);
typedef void (*tout_fn)(const uint32_t *src, u32_any *dst, size_t nblk);
static const tin_fn TIN8[9] = {0, tin_8_1, tin_8_2, tin_8_3, tin_8_4, tin_8_5, tin_8_6, tin_8_7, tin_8_8};
static const tout_fn TOUT8[9] = {0, tout_8_1, tout_8_2, tout_8_3, tout_8_4, tout_8_5, tout_8_6, tout_8_7, tout_8_8};
static const tin_fn TIN16[9] = {0, tin_16_1, tin_16_2, tin_16_3, tin_16_4, tin_16_5, tin_16_6, tin_16_7, tin_16_8};
static const tout_fn TOUT16[9] = {0, tout_16_1, tout_16_2, tout_16_3, tout_16_4, tout_16_5, tout_16_6, tout_16_7, tout_16_8};

static int simd_run(cgps_fn *fn, const int32_t *x, int32_t *y, size_t n_cases)
{
    if (!cgps_xmem_is_exec(fn->slot)) {   /* sealed lazily, many programs at once */
        int rc = cgps_xmem_make_exec(fn->slot);
        if (rc < 0)
            return rc;
    }
    const simd_shape *sh = &SHAPES[fn->target];
    const size_t L = (size_t)sh->lanes, G = L * (size_t)sh->nblocks;
    const size_t k = (size_t)fn->n_inputs, m = (size_t)fn->n_outputs;
    const size_t chunk = CHUNK_CASES / G * G;
    const tin_fn tin = (L == 8 ? TIN8 : TIN16)[k];
    const tout_fn tout = (L == 8 ? TOUT8 : TOUT16)[m];
    simd_kernel kern = (simd_kernel)fn->entry;
    uint32_t xs[CHUNK_CASES * CGPS_NREGS] __attribute__((aligned(64)));
    uint32_t ys[CHUNK_CASES * CGPS_NREGS] __attribute__((aligned(64)));
    const u32_any *xu = (const u32_any *)x;
    u32_any *yu = (u32_any *)y;

    size_t base = 0;
    /* Whole chunks: one input or one output is already in the kernel's layout. */
    for (; n_cases - base >= chunk; base += chunk) {
        const u32_any *in = xu + base * k;
        u32_any *out = yu + base * m;
        if (k > 1)
            tin(in, xs, chunk / L);
        kern((const int32_t *)(k > 1 ? xs : in), (int32_t *)(m > 1 ? ys : out), chunk / G);
        if (m > 1)
            tout(ys, out, chunk / L);
    }
    if (base < n_cases) {
        /* The tail: copy the cases that exist, pad the last group with zeros,
         * and copy back only the real outputs. */
        size_t nb = n_cases - base, ng = (nb + G - 1) / G, whole = nb / L;
        const u32_any *in = xu + base * k;
        tin(in, xs, whole);
        size_t rest = nb - whole * L;
        uint32_t *blk = xs + whole * L * k;
        memset(blk, 0, (ng * G - whole * L) * k * sizeof *xs);
        for (size_t l = 0; l < rest; l++)
            for (size_t r = 0; r < k; r++)
                blk[r * L + l] = in[(whole * L + l) * k + r];
        kern((const int32_t *)xs, (int32_t *)ys, ng);
        u32_any *out = yu + base * m;
        tout(ys, out, whole);
        const uint32_t *yb = ys + whole * L * m;
        for (size_t l = 0; l < rest; l++)
            for (size_t r = 0; r < m; r++)
                out[(whole * L + l) * m + r] = yb[r * L + l];
    }
    return CGPS_OK;
}

/* Prepared cases: the kernel reads the column blocks as they are, and with
 * one output writes the caller's rows directly (one output in blocks of
 * lanes is row-major); only a last partial group goes through scratch. */
static void simd_run_cases(cgps_fn *fn, const cgps_cases *c, size_t start, size_t count,
                           int32_t *y)
{
    const simd_shape *sh = &SHAPES[fn->target];
    const size_t L = (size_t)sh->lanes, G = L * (size_t)sh->nblocks;
    const size_t k = (size_t)fn->n_inputs, m = (size_t)fn->n_outputs;
    const uint32_t *blocks = (const uint32_t *)(L == 8 ? c->blocks8 : c->blocks16);
    if (!blocks) {   /* not prepared for this width: from the rows */
        simd_run(fn, c->rows + start * k, y, count);
        return;
    }
    simd_kernel kern = (simd_kernel)fn->entry;
    const tout_fn tout = (L == 8 ? TOUT8 : TOUT16)[m];
    uint32_t ys[CHUNK_CASES * CGPS_NREGS] __attribute__((aligned(64)));
    blocks += start * k;   /* start is a multiple of CGPS_CASES_PAD, so of L */
    size_t whole = count / G * G;
    if (m == 1) {
        if (whole)
            kern((const int32_t *)blocks, y, whole / G);
    } else {
        const size_t chunk = CHUNK_CASES / G * G;
        for (size_t base = 0; base < whole; base += chunk) {
            size_t nc = whole - base < chunk ? whole - base : chunk;
            kern((const int32_t *)(blocks + base * k), (int32_t *)ys, nc / G);
            tout(ys, (u32_any *)(y + base * m), nc / L);
        }
    }
    if (whole < count) {   /* the padding makes one more whole group readable */
        kern((const int32_t *)(blocks + whole * k), (int32_t *)ys, 1);
        u32_any *out = (u32_any *)(y + whole * m);
        for (size_t l = 0; l < count - whole; l++)
            for (size_t r = 0; r < m; r++)
                out[l * m + r] = ys[(l / L) * m * L + r * L + l % L];
    }
}

int cgps_cases_blocks(const int32_t *x, size_t n, int k, int lanes, int32_t *out)
{
    if (!x || !out)
        return cgps_fail(CGPS_ERR_ARG, "x or out is NULL");
    if (k < 1 || k > CGPS_NREGS)
        return cgps_fail(CGPS_ERR_ARG, "k must be 1..%d, got %d", CGPS_NREGS, k);
    if (lanes != 8 && lanes != 16)
        return cgps_fail(CGPS_ERR_ARG, "lanes must be 8 or 16, got %d", lanes);
    const size_t L = (size_t)lanes, K = (size_t)k, whole = n / L;
    const size_t padded = (n + CGPS_CASES_PAD - 1) / CGPS_CASES_PAD * CGPS_CASES_PAD;
    (L == 8 ? TIN8 : TIN16)[k]((const u32_any *)x, (uint32_t *)out, whole);
    uint32_t *blk = (uint32_t *)out + whole * L * K;
    memset(blk, 0, (padded - whole * L) * K * sizeof *blk);
    const u32_any *in = (const u32_any *)x + whole * L * K;
    for (size_t l = 0; l < n - whole * L; l++)
        for (size_t r = 0; r < K; r++)
            blk[r * L + l] = in[l * K + r];
    return CGPS_OK;
}

/* fn->aux of this back end: the size of the image (code, padding, pool) and,
 * for emit-only code, the image itself. */
struct simd_aux {
    size_t image_size;
    size_t n_words;                   /* the program, to render the listing later */
    uint32_t words[CGPS_MAX_WORDS];
    uint8_t bytes[];
};

/* fn->render_listing: emit again with the listing on; the bytes must match. */
static int render_listing(cgps_fn *fn)
{
    const struct simd_aux *aux = fn->aux;
    const simd_shape *sh = &SHAPES[fn->target];
    size_t cap = image_bound(sh, aux->n_words);
    uint8_t *scratch = malloc(cap);
    if (!scratch)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory");
    struct kernel_args a = {aux->words, aux->n_words, fn->n_inputs, fn->n_outputs};
    size_t code_len, total;
    int rc = emit_two_pass(sh, scratch, cap, kernel_body, &a, &fn->listing, &code_len, &total);
    if (rc == CGPS_OK && (code_len != fn->code_size || memcmp(scratch, fn->code, code_len)))
        rc = cgps_fail(CGPS_ERR_ARG, "internal error: the listing pass emitted other bytes");
    free(scratch);
    return rc;
}

static int refuse_run(cgps_fn *fn, const int32_t *x, int32_t *y, size_t n_cases)
{
    (void)fn; (void)x; (void)y; (void)n_cases;
    return cgps_fail(CGPS_ERR_UNSUPPORTED, "this code was emitted for inspection only");
}

int cgps_simd_compile(const uint32_t *words, size_t n_words, cgps_fn *fn)
{
    if (fn->target != CGPS_TARGET_AVX2 && fn->target != CGPS_TARGET_AVX512)
        return cgps_fail(CGPS_ERR_ARG, "simd: unknown target %d", fn->target);
    const simd_shape *sh = &SHAPES[fn->target];
    size_t cap = image_bound(sh, n_words);
    struct simd_aux *aux = malloc(sizeof *aux);
    if (!aux)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory");
    fn->aux = aux;   /* freed with fn */
    aux->n_words = n_words;
    memcpy(aux->words, words, n_words * sizeof *words);
    /* Emit into scratch, then copy the image into code memory, packed
     * beside other programs; sealed at the first run, many programs with
     * one mprotect. */
    uint8_t *scratch = malloc(cap), *buf;
    if (!scratch)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory");
    struct kernel_args a = {words, n_words, fn->n_inputs, fn->n_outputs};
    size_t code_len, total;
    int rc = emit_two_pass(sh, scratch, cap, kernel_body, &a, NULL, &code_len, &total);
    if (rc == CGPS_OK)
        rc = cgps_xmem_copy_in(scratch, total, &fn->slot, &buf);
    free(scratch);
    if (rc < 0)
        return rc;
    aux->image_size = total;
    fn->entry = buf;
    fn->code = buf;
    fn->code_size = code_len;
    fn->run = simd_run;
    fn->run_cases = simd_run_cases;
    fn->render_listing = render_listing;
    return CGPS_OK;
}

/* ---- own block of cgps.h: emit only, whitelist, ceiling ---- */

/* fn.c's cgps_simd_emit_only: fn is made and freed there; this fills it. */
int cgps_simd_emit_plain(const uint32_t *words, size_t n_words, cgps_fn *fn)
{
    if (fn->target != CGPS_TARGET_AVX2 && fn->target != CGPS_TARGET_AVX512)
        return cgps_fail(CGPS_ERR_ARG, "simd: unknown target %d", fn->target);
    const simd_shape *sh = &SHAPES[fn->target];
    size_t cap = image_bound(sh, n_words);
    struct simd_aux *aux = malloc(sizeof *aux + cap);
    if (!aux)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory");
    fn->aux = aux;   /* plain heap memory, never executable; freed with fn */
    aux->n_words = n_words;
    memcpy(aux->words, words, n_words * sizeof *words);
    uint8_t *buf = aux->bytes;
    struct kernel_args a = {words, n_words, fn->n_inputs, fn->n_outputs};
    size_t code_len, total;
    int rc = emit_two_pass(sh, buf, cap, kernel_body, &a, &fn->listing, &code_len, &total);
    if (rc == CGPS_OK && fn->listing.oom)
        rc = cgps_fail(CGPS_ERR_NOMEM, "out of memory for the listing");
    if (rc < 0)
        return rc;
    aux->image_size = total;
    fn->code = buf;
    fn->code_size = code_len;
    fn->run = refuse_run;
    return CGPS_OK;
}

const uint8_t *cgps_simd_image(const cgps_fn *fn, size_t *size)
{
    int ours = fn && (fn->target == CGPS_TARGET_AVX2 || fn->target == CGPS_TARGET_AVX512) &&
               fn->aux;
    if (size)
        *size = ours ? ((const struct simd_aux *)fn->aux)->image_size : 0;
    return ours ? fn->code : NULL;
}

const char *cgps_simd_whitelist(int target)
{
    static char text[2][256];
    if (target != CGPS_TARGET_AVX2 && target != CGPS_TARGET_AVX512)
        return "";
    char *t = text[target - 1];
    if (!t[0]) {
        size_t len = 0;
        for (const char *const *w = SHAPES[target].whitelist; *w; w++)
            len += (size_t)snprintf(t + len, 256 - len, "%s%s", len ? " " : "", *w);
    }
    return t;
}

/* The limit kernel (limit.c): the instruction forms gp_insn emits, in a loop
 * of `rdi` iterations with no loads or stores, but on as many independent
 * chains as the register file holds: instruction j updates accumulator
 * j % NACC in place from a register that is never written (or a pool
 * constant); a shift by a register masks that operand with 31 into the last
 * register first.  AVX2: 14 accumulators, ymm14 the operand, ymm15 the
 * count; AVX-512: 30, zmm30, zmm31.  Emitted with the listing on, so every
 * instruction is checked against the whitelist. */
struct limit_args {
    const uint32_t *words;
    size_t n;
};

static void limit_body(emitter *e, const void *arg)
{
    const struct limit_args *a = arg;
    const int nacc = e->sh->nvregs - 2, opnd = nacc, count = nacc + 1;
    for (int r = 0; r < e->sh->nvregs; r++)
        vzero(e, r);                                         /* vpxor v, v, v */
    size_t top = e->cb.len;
    for (size_t i = 0; i < a->n; i++) {
        uint32_t w = a->words[i];
        int op = CGPS_OP(w), d = (int)(i % (size_t)nacc);
        if (CGPS_IMMFLAG(w) && (op == OP_SHL || op == OP_SHR)) {
            vshift_imm(e, op == OP_SHR, d, d, CGPS_X(w) & 31);  /* vpslld/vpsrld d, d, x & 31 */
        } else if (CGPS_IMMFLAG(w)) {
            v3(e, &GP_OPS[op], d, d, K(e, (uint32_t)CGPS_X(w))); /* op d, d, [rip + pool(x)] */
        } else if (op == OP_SHL || op == OP_SHR) {
            v3(e, &GP_OPS[OP_AND], count, opnd, K(e, 31));    /* vpand(d) count, opnd, [31] */
            v3(e, &GP_OPS[op], d, d, R(count));               /* vpsllvd/vpsrlvd d, d, count */
        } else {
            v3(e, &GP_OPS[op], d, d, R(opnd));                /* op d, d, opnd */
        }
    }
    dec_r64(e, RDI);                                         /* dec rdi */
    jne_back(e, top);                                        /* jne top */
    epilogue(e);                                             /* vzeroupper; ret */
}

int cgps_simd_limit_kernel(int target, const uint32_t *words, size_t n_words, uint8_t **image,
                           size_t *size, int *cases_per_op)
{
    if (target != CGPS_TARGET_AVX2 && target != CGPS_TARGET_AVX512)
        return cgps_fail(CGPS_ERR_ARG, "simd: unknown target %d", target);
    const simd_shape *sh = &SHAPES[target];
    size_t cap = image_bound(sh, n_words);
    uint8_t *buf = malloc(cap);
    if (!buf)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory");
    cgps_text lst = {0};
    size_t code_len, total;
    struct limit_args a = {words, n_words};
    int rc = emit_two_pass(sh, buf, cap, limit_body, &a, &lst, &code_len, &total);
    cgps_text_free(&lst);
    if (rc < 0) {
        free(buf);
        return rc;
    }
    *image = buf;
    *size = total;
    *cases_per_op = sh->lanes;
    return CGPS_OK;
}
