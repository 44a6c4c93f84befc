/* simd_emit.c: the "simd" back end, AVX2 (ymm, 8 lanes) and AVX-512 (zmm,
 * 16 lanes) machine code for a program, VEX / EVEX encoded here.
 *
 * The generated kernel is `void kernel(const int32_t *xs, int32_t *ys,
 * size_t n_groups)` (System V: rdi, rsi, rdx).  A group is NBLOCKS
 * independent blocks of LANES cases; block b keeps GP register r in vector
 * register b*8 + r, and every GP instruction is emitted once per block, side
 * by side, so that the out-of-order core always has independent work (one
 * block alone is a chain of dependent instructions).  AVX2 has 16 ymm: 2
 * blocks x 8 registers, no spare; AVX-512 has 32 zmm: 3 blocks and a spare
 * for shift counts.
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
 * Every instruction goes through vinsn(), which checks its mnemonic against
 * the whitelist (data, read by the tests) and writes the Intel-syntax
 * listing in capstone's spelling.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "internal.h"

/* ---- the instructions this file may ever emit ---- */
static const char *const WHITELIST_AVX2[] = {
    "vmovdqu", "vpxor", "vpaddd", "vpsubd", "vpmulld", "vpslld", "vpsrld",
    "vpsllvd", "vpsrlvd", "vpor", "vpand", "add", "dec", "jne", "vzeroupper", "ret", NULL};
static const char *const WHITELIST_AVX512[] = {
    "vmovdqu32", "vpxord", "vpaddd", "vpsubd", "vpmulld", "vpslld", "vpsrld",
    "vpsllvd", "vpsrlvd", "vpord", "vpandd", "add", "dec", "jne", "vzeroupper", "ret", NULL};

/* ---- hardware numbers ---- */
enum { RSP = 4, RSI = 6, RDI = 7, RDX = 2 };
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
    [CGPS_TARGET_AVX512] = {16, 64, 3, 32, 1, 4, WHITELIST_AVX512},
};

/* ---- the emitter ---- */
#define POOL_MAX (CGPS_MAX_WORDS + 1)   /* every immediate distinct, plus the mask 31 */
#define POOL_HASH 1024

typedef struct {
    const simd_shape *sh;
    cgps_codebuf cb;
    cgps_text *lst;          /* NULL in the sizing pass */
    size_t pool_at;          /* offset of the pool from the start of the code */
    uint32_t pool[POOL_MAX];
    int npool;
    int16_t hash[POOL_HASH]; /* value -> pool index + 1 */
    int err;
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

/* capstone's number spelling: decimal below 10, hex above. */
static const char *num(char *buf, long v)
{
    if (v < 0)
        snprintf(buf, 24, v > -10 ? "-%ld" : "-0x%lx", -v);
    else
        snprintf(buf, 24, v < 10 ? "%ld" : "0x%lx", v);
    return buf;
}

static const char *vname(const emitter *e, char *buf, int r)
{
    snprintf(buf, 8, "%cmm%d", e->sh->evex ? 'z' : 'y', r);
    return buf;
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

static void check_whitelist(emitter *e, const char *mn)
{
    for (const char *const *w = e->sh->whitelist; *w; w++)
        if (!strcmp(*w, mn))
            return;
    if (!e->err)
        e->err = cgps_fail(CGPS_ERR_WHITELIST, "the emitter refused '%s'", mn);
}

/* Record the listing line for the instruction that starts at `at`. */
static void list(emitter *e, size_t at, const char *mn, const char *ops)
{
    check_whitelist(e, mn);
    if (e->lst)
        cgps_text_printf(e->lst, "%zx\t%s%s%s\n", at, mn, *ops ? " " : "", ops);
}

/* Text of an rm operand. */
static void rm_text(emitter *e, char *out, size_t cap, const rmop *rm)
{
    char b1[24];
    const char *size = e->sh->evex ? "zmmword" : "ymmword";
    if (rm->kind == RM_REG) {
        vname(e, out, rm->reg);
    } else if (rm->kind == RM_RIP) {
        /* the displacement is relative to the end of the instruction, which
         * vinsn() patches in; the text shows it the same way. */
        snprintf(out, cap, "%s ptr [rip + %%s]%s", rm->bcst ? "dword" : size,
                 rm->bcst ? "{1to16}" : "");
    } else {
        static const char *gp[8] = {"rax", "rcx", "rdx", "rbx", "rsp", "rbp", "rsi", "rdi"};
        if (rm->disp == 0)
            snprintf(out, cap, "%s ptr [%s]", size, gp[rm->reg]);
        else
            snprintf(out, cap, "%s ptr [%s %c %s]", size, gp[rm->reg], rm->disp < 0 ? '-' : '+',
                     num(b1, rm->disp < 0 ? -(long)rm->disp : rm->disp));
    }
}

/* Emit one VEX- or EVEX-encoded instruction:
 *   opcode in `map` with implied prefix `pp`, ModRM.reg = `reg` (a register or
 *   an opcode /digit), vvvv = `vvvv` (-1: unused, 1111b), ModRM.rm = `rm`,
 *   then an imm8 when imm8 >= 0.
 * `text` is the operand text with one %s where a rip displacement goes. */
static void vinsn(emitter *e, const char *mn, int map, int pp, uint8_t opcode, int reg,
                  int vvvv, rmop rm, int imm8, const char *text)
{
    cgps_codebuf *cb = &e->cb;
    size_t at = cb->len;
    int rmreg = rm.kind == RM_REG ? rm.reg : rm.kind == RM_BASE ? rm.reg : 0;
    int v = vvvv < 0 ? 0 : vvvv;
    if (!e->sh->evex) {
        uint8_t r_ = !(reg & 8), b_ = !(rmreg & 8), vv = (uint8_t)(~v & 15);
        if (map == MAP_0F && b_) {
            cgps_cb_byte(cb, 0xC5);                                        /* VEX, 2 bytes */
            cgps_cb_byte(cb, (uint8_t)(r_ << 7 | vv << 3 | 1 << 2 | pp));  /* R vvvv L=1 pp */
        } else {
            cgps_cb_byte(cb, 0xC4);                                        /* VEX, 3 bytes */
            cgps_cb_byte(cb, (uint8_t)(r_ << 7 | 1 << 6 | b_ << 5 | map)); /* R X B mmmmm */
            cgps_cb_byte(cb, (uint8_t)(0 << 7 | vv << 3 | 1 << 2 | pp));   /* W=0 vvvv L=1 pp */
        }
    } else {
        /* EVEX: 62, then R X B R' 0 0 m m; W vvvv 1 pp; z L'L b V' aaa. */
        uint8_t r_ = !(reg & 8), rr_ = !(reg & 16);
        uint8_t b_ = !(rmreg & 8);
        uint8_t x_ = rm.kind == RM_REG ? !(rmreg & 16) : 1;   /* X extends a register rm */
        uint8_t vv = (uint8_t)(~v & 15), vh_ = !(v & 16);
        cgps_cb_byte(cb, 0x62);
        cgps_cb_byte(cb, (uint8_t)(r_ << 7 | x_ << 6 | b_ << 5 | rr_ << 4 | map));
        cgps_cb_byte(cb, (uint8_t)(0 << 7 | vv << 3 | 1 << 2 | pp));
        cgps_cb_byte(cb, (uint8_t)(0 << 7 | 2 << 5 | (rm.bcst ? 1 : 0) << 4 | vh_ << 3 | 0));
    }
    cgps_cb_byte(cb, opcode);
    long ripdisp = 0;
    if (rm.kind == RM_REG) {
        cgps_cb_byte(cb, (uint8_t)(0xC0 | (reg & 7) << 3 | (rm.reg & 7)));   /* mod=11 */
    } else if (rm.kind == RM_RIP) {
        cgps_cb_byte(cb, (uint8_t)(0x05 | (reg & 7) << 3));                  /* mod=00 rm=101 */
        size_t end = cb->len + 4 + (imm8 >= 0);
        ripdisp = (long)(e->pool_at + (size_t)rm.disp * (size_t)e->sh->pool_entry) - (long)end;
        cgps_cb_u32(cb, (uint32_t)ripdisp);
    } else {
        /* base + disp; EVEX scales a disp8 by the vector size (no broadcast here) */
        int n = e->sh->evex ? e->sh->vbytes : 1;
        int sib = (rm.reg & 7) == RSP;
        if (rm.disp == 0 && (rm.reg & 7) != 5) {
            cgps_cb_byte(cb, (uint8_t)(0x00 | (reg & 7) << 3 | (rm.reg & 7)));
            if (sib) cgps_cb_byte(cb, 0x24);
        } else if (rm.disp % n == 0 && rm.disp / n >= -128 && rm.disp / n <= 127) {
            cgps_cb_byte(cb, (uint8_t)(0x40 | (reg & 7) << 3 | (rm.reg & 7)));
            if (sib) cgps_cb_byte(cb, 0x24);
            cgps_cb_byte(cb, (uint8_t)(int8_t)(rm.disp / n));
        } else {
            cgps_cb_byte(cb, (uint8_t)(0x80 | (reg & 7) << 3 | (rm.reg & 7)));
            if (sib) cgps_cb_byte(cb, 0x24);
            cgps_cb_u32(cb, (uint32_t)rm.disp);
        }
    }
    if (imm8 >= 0)
        cgps_cb_byte(cb, (uint8_t)imm8);
    char dbuf[24], line[160];
    snprintf(line, sizeof line, text, num(dbuf, ripdisp));
    list(e, at, mn, line);
}

/* ---- instructions in the vocabulary of the back end ---- */

static const char *mn(const emitter *e, const char *avx2, const char *avx512)
{
    return e->sh->evex ? avx512 : avx2;
}

/* op d, s, rm  (three-operand form: d in ModRM.reg, s in vvvv) */
static void v3(emitter *e, const vop *op, int d, int s, rmop rm)
{
    char a[8], b[8], c[96], text[160];
    rm_text(e, c, sizeof c, &rm);
    snprintf(text, sizeof text, "%s, %s, %s", vname(e, a, d), vname(e, b, s), c);
    vinsn(e, mn(e, op->avx2, op->avx512), op->map, PP_66, op->opcode, d, s, rm, -1, text);
}

/* vpslld/vpsrld d, s, imm8 */
static void vshift_imm(emitter *e, int which, int d, int s, int count)
{
    char a[8], b[8], c[24], text[80];
    snprintf(text, sizeof text, "%s, %s, %s", vname(e, a, d), vname(e, b, s), num(c, count));
    vinsn(e, SHIFT_IMM[which].name, MAP_0F, PP_66, 0x72, SHIFT_IMM[which].digit, d, R(s),
          count, text);
}

/* vmovdqu(32) v, [base + disp] */
static void vload(emitter *e, int v, int base, int32_t disp)
{
    char a[8], c[96], text[128];
    rmop rm = {RM_BASE, base, disp, 0};
    rm_text(e, c, sizeof c, &rm);
    snprintf(text, sizeof text, "%s, %s", vname(e, a, v), c);
    vinsn(e, mn(e, MOVDQU.avx2, MOVDQU.avx512), MAP_0F, PP_F3, MOVDQU.load, v, -1, rm, -1, text);
}

/* vmovdqu(32) [base + disp], v */
static void vstore(emitter *e, int base, int32_t disp, int v)
{
    char a[8], c[96], text[128];
    rmop rm = {RM_BASE, base, disp, 0};
    rm_text(e, c, sizeof c, &rm);
    snprintf(text, sizeof text, "%s, %s", c, vname(e, a, v));
    vinsn(e, mn(e, MOVDQU.avx2, MOVDQU.avx512), MAP_0F, PP_F3, MOVDQU.store, v, -1, rm, -1, text);
}

/* A pool constant as an rm operand. */
static rmop K(emitter *e, uint32_t v)
{
    return (rmop){RM_RIP, 0, pool_index(e, v), e->sh->evex};
}

/* add r64, imm (83 /0 ib or 81 /0 id, REX.W) */
static void add_imm(emitter *e, int r, int32_t imm)
{
    static const char *gp[8] = {"rax", "rcx", "rdx", "rbx", "rsp", "rbp", "rsi", "rdi"};
    char b[24], text[48];
    size_t at = e->cb.len;
    if (imm >= -128 && imm <= 127) {
        cgps_cb_byte(&e->cb, 0x48);                          /* REX.W */
        cgps_cb_byte(&e->cb, 0x83);                          /* add r/m64, imm8 */
        cgps_cb_byte(&e->cb, (uint8_t)(0xC0 | r));
        cgps_cb_byte(&e->cb, (uint8_t)(int8_t)imm);
    } else {
        cgps_cb_byte(&e->cb, 0x48);                          /* REX.W */
        cgps_cb_byte(&e->cb, 0x81);                          /* add r/m64, imm32 */
        cgps_cb_byte(&e->cb, (uint8_t)(0xC0 | r));
        cgps_cb_u32(&e->cb, (uint32_t)imm);
    }
    snprintf(text, sizeof text, "%s, %s", gp[r], num(b, imm));
    list(e, at, "add", text);
}

static void dec_r64(emitter *e, int r, const char *name)
{
    size_t at = e->cb.len;
    cgps_cb_byte(&e->cb, 0x48);                              /* REX.W */
    cgps_cb_byte(&e->cb, 0xFF);                              /* dec r/m64: FF /1 */
    cgps_cb_byte(&e->cb, (uint8_t)(0xC8 | r));
    list(e, at, "dec", name);
}

/* jne back to `target` */
static void jne_back(emitter *e, size_t target)
{
    char text[24];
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
    char b[24];
    snprintf(text, sizeof text, "%s", num(b, (long)target));
    list(e, at, "jne", text);
}

static void epilogue(emitter *e)
{
    size_t at = e->cb.len;
    cgps_cb_bytes(&e->cb, (const uint8_t[]){0xC5, 0xF8, 0x77}, 3);   /* vzeroupper */
    list(e, at, "vzeroupper", "");
    at = e->cb.len;
    cgps_cb_byte(&e->cb, 0xC3);                                      /* ret */
    list(e, at, "ret", "");
}

/* ---- one GP instruction for one block ---- */

/* Registers of block b: GP register r lives in vector register b*8 + r. */
#define VR(b, r) ((b) * CGPS_NREGS + (r))

static void gp_insn(emitter *e, uint32_t w, int blk)
{
    int op = CGPS_OP(w), rd = CGPS_RD(w), rs = CGPS_RS(w), x = CGPS_X(w);
    int d = VR(blk, rd), s = VR(blk, rs);
    if (CGPS_IMMFLAG(w)) {
        if (op == OP_SHL || op == OP_SHR)
            vshift_imm(e, op == OP_SHR, d, s, x & 31);
        else
            v3(e, &GP_OPS[op], d, s, K(e, (uint32_t)x));
        return;
    }
    int t = VR(blk, x);
    if (op != OP_SHL && op != OP_SHR) {
        v3(e, &GP_OPS[op], d, s, R(t));
        return;
    }
    /* by a register: count = rt & 31 first (vpsllvd gives 0 for >= 32) */
    const vop *and_ = &GP_OPS[OP_AND];
    int spare = e->sh->nblocks * CGPS_NREGS;
    if (spare < e->sh->nvregs) {                 /* a free vector register */
        v3(e, and_, spare, t, K(e, 31));
        v3(e, &GP_OPS[op], d, s, R(spare));
    } else if (rd != rs) {                       /* rd is free until written */
        v3(e, and_, d, t, K(e, 31));
        v3(e, &GP_OPS[op], d, s, R(d));
    } else {                                     /* borrow a register via the red zone */
        int victim = VR(blk, (rd + 1) % 8 == x ? (rd + 2) % 8 : (rd + 1) % 8);
        int32_t slot = -e->sh->vbytes;           /* leaf function: [rsp - 64..0) is ours */
        vstore(e, RSP, slot, victim);
        v3(e, and_, victim, t, K(e, 31));
        v3(e, &GP_OPS[op], d, s, R(victim));
        vload(e, victim, RSP, slot);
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
                vload(e, VR(b, r), RDI, (b * k + r) * vb);
            } else {
                char a[8], text[40];
                vname(e, a, VR(b, r));
                snprintf(text, sizeof text, "%s, %s, %s", a, a, a);
                vinsn(e, mn(e, GP_OPS[OP_XOR].avx2, GP_OPS[OP_XOR].avx512), MAP_0F, PP_66,
                      GP_OPS[OP_XOR].opcode, VR(b, r), VR(b, r), R(VR(b, r)), -1, text);
            }
        }
    for (size_t i = 0; i < n_words; i++)
        for (int b = 0; b < nb; b++)
            gp_insn(e, words[i], b);
    for (int b = 0; b < nb; b++)
        for (int r = 0; r < m; r++)
            vstore(e, RSI, (b * m + r) * vb, VR(b, r));
    add_imm(e, RDI, nb * k * vb);
    add_imm(e, RSI, nb * m * vb);
    dec_r64(e, RDX, "rdx");
    jne_back(e, top);
    epilogue(e);
}

/* An upper bound of the kernel's bytes (the spill path is 4 instructions of
 * at most 11 bytes; loads, stores, zeroing 11; the loop tail 21). */
static size_t code_bound(const simd_shape *sh, size_t n_words)
{
    return (size_t)sh->nblocks * (n_words * 44 + 2 * CGPS_NREGS * 12) + 64;
}

/* Two passes: the first sizes the code (rip displacements need the pool's
 * offset), the second writes the final bytes and the listing. */
typedef void (*body_fn)(emitter *e, const void *arg);

static int emit_two_pass(const simd_shape *sh, uint8_t *buf, size_t cap, body_fn body,
                         const void *arg, cgps_text *lst, size_t *code_len, size_t *total)
{
    emitter *e = calloc(1, sizeof *e);
    if (!e)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory");
    int rc = CGPS_OK;
    size_t len = 0;
    for (int pass = 0; pass < 2; pass++) {
        size_t pool_at = (len + 63) & ~(size_t)63;
        memset(e, 0, sizeof *e);
        e->sh = sh;
        e->cb = (cgps_codebuf){buf, 0, cap, 0};
        e->lst = pass ? lst : NULL;
        e->pool_at = pool_at;
        body(e, arg);
        if (e->err) { rc = e->err; break; }
        if (pass && e->cb.len != len) { rc = cgps_fail(CGPS_ERR_CODE_SPACE, "code size changed"); break; }
        len = e->cb.len;
        if (pass) {
            size_t end = pool_at + (size_t)e->npool * (size_t)sh->pool_entry;
            if (e->cb.overflow || end > cap) {
                rc = cgps_fail(CGPS_ERR_CODE_SPACE, "the code buffer would overflow");
                break;
            }
            memset(buf + len, 0xCC, pool_at - len);             /* int3 padding */
            for (int i = 0; i < e->npool; i++)
                for (int j = 0; j < sh->pool_entry / 4; j++)
                    memcpy(buf + pool_at + (size_t)(i * sh->pool_entry + 4 * j), &e->pool[i], 4);
            *code_len = len;
            *total = end;
        } else if (e->cb.overflow) {
            rc = cgps_fail(CGPS_ERR_CODE_SPACE, "the code buffer would overflow");
            break;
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

typedef void (*simd_kernel)(const int32_t *xs, int32_t *ys, size_t n_groups);

/* Cases per chunk of scratch: 512 cases x 8 registers x 4 bytes = 16 KiB in
 * and as much out, in L1 while the kernel runs. */
#define CHUNK_CASES 512

/* dst[(c / L) * K * L + r * L + c % L] = src[c * K + r] for whole blocks of
 * L cases: compiled once per (L, K) so the loops have constant bounds. */
#define TRANSPOSE(L, K)                                                                  \
    static void tin_##L##_##K(const uint32_t *src, uint32_t *dst, size_t nblk)           \
    {                                                                                    \
        for (size_t blk = 0; blk < nblk; blk++, src += L * K, dst += L * K)              \
            _Pragma("GCC unroll 16") for (int l = 0; l < L; l++)                         \
                _Pragma("GCC unroll 8") for (int r = 0; r < K; r++)                      \
                    dst[r * L + l] = src[l * K + r];                                     \
    }                                                                                    \
    static void tout_##L##_##K(const uint32_t *src, uint32_t *dst, size_t nblk)          \
    {                                                                                    \
        for (size_t blk = 0; blk < nblk; blk++, src += L * K, dst += L * K)              \
            _Pragma("GCC unroll 16") for (int l = 0; l < L; l++)                         \
                _Pragma("GCC unroll 8") for (int r = 0; r < K; r++)                      \
                    dst[l * K + r] = src[r * L + l];                                     \
    }
#define TRANSPOSES(L) TRANSPOSE(L, 1) TRANSPOSE(L, 2) TRANSPOSE(L, 3) TRANSPOSE(L, 4) \
    TRANSPOSE(L, 5) TRANSPOSE(L, 6) TRANSPOSE(L, 7) TRANSPOSE(L, 8)
TRANSPOSES(8)
TRANSPOSES(16)

typedef void (*transpose_fn)(const uint32_t *src, uint32_t *dst, size_t nblk);
static const transpose_fn TIN8[9] = {0, tin_8_1, tin_8_2, tin_8_3, tin_8_4, tin_8_5, tin_8_6, tin_8_7, tin_8_8};
static const transpose_fn TOUT8[9] = {0, tout_8_1, tout_8_2, tout_8_3, tout_8_4, tout_8_5, tout_8_6, tout_8_7, tout_8_8};
static const transpose_fn TIN16[9] = {0, tin_16_1, tin_16_2, tin_16_3, tin_16_4, tin_16_5, tin_16_6, tin_16_7, tin_16_8};
static const transpose_fn TOUT16[9] = {0, tout_16_1, tout_16_2, tout_16_3, tout_16_4, tout_16_5, tout_16_6, tout_16_7, tout_16_8};

static int simd_run(cgps_fn *fn, const int32_t *x, int32_t *y, size_t n_cases)
{
    const simd_shape *sh = &SHAPES[fn->target];
    const size_t L = (size_t)sh->lanes, G = L * (size_t)sh->nblocks;
    const size_t k = (size_t)fn->n_inputs, m = (size_t)fn->n_outputs;
    const size_t chunk = CHUNK_CASES / G * G;
    const transpose_fn tin = (L == 8 ? TIN8 : TIN16)[k], tout = (L == 8 ? TOUT8 : TOUT16)[m];
    simd_kernel kern = (simd_kernel)fn->entry;
    uint32_t xs[CHUNK_CASES * CGPS_NREGS] __attribute__((aligned(64)));
    uint32_t ys[CHUNK_CASES * CGPS_NREGS] __attribute__((aligned(64)));
    const uint32_t *xu = (const uint32_t *)x;
    uint32_t *yu = (uint32_t *)y;

    size_t base = 0;
    /* Whole chunks: one input or one output is already in the kernel's layout. */
    for (; n_cases - base >= chunk; base += chunk) {
        const uint32_t *in = xu + base * k;
        uint32_t *out = yu + base * m;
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
        const uint32_t *in = xu + base * k;
        tin(in, xs, whole);
        size_t rest = nb - whole * L;
        uint32_t *blk = xs + whole * L * k;
        memset(blk, 0, (ng * G - whole * L) * k * sizeof *xs);
        for (size_t l = 0; l < rest; l++)
            for (size_t r = 0; r < k; r++)
                blk[r * L + l] = in[(whole * L + l) * k + r];
        kern((const int32_t *)xs, (int32_t *)ys, ng);
        uint32_t *out = yu + base * m;
        tout(ys, out, whole);
        const uint32_t *yb = ys + whole * L * m;
        for (size_t l = 0; l < rest; l++)
            for (size_t r = 0; r < m; r++)
                out[(whole * L + l) * m + r] = yb[r * L + l];
    }
    return CGPS_OK;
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
    size_t cap = code_bound(sh, n_words) + 64 + POOL_MAX * (size_t)sh->pool_entry;
    uint8_t *buf;
    int rc = cgps_xmem_reserve(cap, &buf, &fn->slot);
    if (rc < 0)
        return rc;
    struct kernel_args a = {words, n_words, fn->n_inputs, fn->n_outputs};
    size_t code_len, total;
    rc = emit_two_pass(sh, buf, cap, kernel_body, &a, &fn->listing, &code_len, &total);
    if (rc < 0)
        return rc;
    if ((rc = cgps_xmem_seal(fn->slot, total)) < 0)
        return rc;
    fn->entry = buf;
    fn->code = buf;
    fn->code_size = code_len;
    fn->run = simd_run;
    return CGPS_OK;
}

/* ---- own block of cgps.h: emit only, whitelist, ceiling ---- */

int cgps_simd_emit_only(const uint32_t *words, size_t n_words, int n_inputs, int n_outputs,
                        int target, cgps_fn **out)
{
    int rc;
    if (!out)
        return cgps_fail(CGPS_ERR_ARG, "out is NULL");
    *out = NULL;
    if ((rc = cgps_validate_shape(n_inputs, n_outputs)) < 0)
        return rc;
    if ((rc = cgps_validate_words(words, n_words)) < 0)
        return rc;
    if (target != CGPS_TARGET_AVX2 && target != CGPS_TARGET_AVX512)
        return cgps_fail(CGPS_ERR_ARG, "simd: unknown target %d", target);
    const simd_shape *sh = &SHAPES[target];
    cgps_fn *fn = calloc(1, sizeof *fn);
    size_t cap = code_bound(sh, n_words) + 64 + POOL_MAX * (size_t)sh->pool_entry;
    uint8_t *buf = malloc(cap);
    if (!fn || !buf) {
        free(fn);
        free(buf);
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory");
    }
    fn->target = target;
    fn->n_inputs = n_inputs;
    fn->n_outputs = n_outputs;
    fn->n_words = n_words;
    fn->aux = buf;   /* plain heap memory, never executable; freed with fn */
    struct kernel_args a = {words, n_words, n_inputs, n_outputs};
    size_t code_len, total;
    rc = emit_two_pass(sh, buf, cap, kernel_body, &a, &fn->listing, &code_len, &total);
    if (rc == CGPS_OK && fn->listing.oom)
        rc = cgps_fail(CGPS_ERR_NOMEM, "out of memory for the listing");
    if (rc < 0) {
        cgps_fn_free(fn);
        return rc;
    }
    fn->code = buf;
    fn->code_size = code_len;
    fn->run = refuse_run;
    *out = fn;
    return CGPS_OK;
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

/* The ceiling: the same instruction forms as a program, in the program's
 * mix (each operator equally often, half of them with an immediate), but
 * with no dependency chain longer than the registers allow: instruction j
 * of a block writes r(j%8) from r((j+3)%8) and r((j+5)%8), so each result is
 * needed 5 instructions later and eight chains run side by side per block.
 * `rdi` iterations of a loop of n_words such instructions per block. */
struct ceiling_args {
    uint32_t words[CGPS_MAX_WORDS];
    size_t n;
};

static void ceiling_body(emitter *e, const void *arg)
{
    const struct ceiling_args *a = arg;
    for (int b = 0; b < e->sh->nblocks; b++)
        for (int r = 0; r < CGPS_NREGS; r++) {
            char v[8], text[40];
            vname(e, v, VR(b, r));
            snprintf(text, sizeof text, "%s, %s, %s", v, v, v);
            vinsn(e, mn(e, GP_OPS[OP_XOR].avx2, GP_OPS[OP_XOR].avx512), MAP_0F, PP_66,
                  GP_OPS[OP_XOR].opcode, VR(b, r), VR(b, r), R(VR(b, r)), -1, text);
        }
    size_t top = e->cb.len;
    for (size_t i = 0; i < a->n; i++)
        for (int b = 0; b < e->sh->nblocks; b++)
            gp_insn(e, a->words[i], b);
    dec_r64(e, RDI, "rdi");
    jne_back(e, top);
    epilogue(e);
}

int cgps_simd_ceiling(int target, uint64_t iterations, uint32_t seed, double *seconds,
                      uint64_t *gp_ops)
{
    if (target != CGPS_TARGET_AVX2 && target != CGPS_TARGET_AVX512)
        return cgps_fail(CGPS_ERR_ARG, "simd: unknown target %d", target);
    if (!cgps_target_supported(target))
        return cgps_fail(CGPS_ERR_UNSUPPORTED, "%s code cannot run on this machine",
                         target == CGPS_TARGET_AVX2 ? "AVX2" : "AVX-512");
    if (iterations == 0 || !seconds || !gp_ops)
        return cgps_fail(CGPS_ERR_ARG, "iterations must be > 0 and outputs non-NULL");
    struct ceiling_args local;
    local.n = CGPS_MAX_WORDS;
    uint32_t s = seed ? seed : 1;
    for (size_t j = 0; j < local.n; j++) {
        s = s * 1664525u + 1013904223u;                 /* LCG (Numerical Recipes) */
        uint32_t op = (s >> 8) % 8, imm = (s >> 20) & 1;
        uint32_t rd = (uint32_t)(j % 8), rs = (uint32_t)((j + 3) % 8);
        uint32_t x = imm ? (s >> 3) % (CGPS_IMM_MAX + 1) : (uint32_t)((j + 5) % 8);
        local.words[j] = op | rd << 3 | rs << 6 | imm << 9 | x << 10;
    }
    const simd_shape *sh = &SHAPES[target];
    size_t cap = code_bound(sh, local.n) + 64 + POOL_MAX * (size_t)sh->pool_entry;
    uint8_t *buf;
    cgps_xslot *slot;
    int rc = cgps_xmem_reserve(cap, &buf, &slot);
    if (rc < 0)
        return rc;
    cgps_text lst = {0};
    size_t code_len, total;
    rc = emit_two_pass(sh, buf, cap, ceiling_body, &local, &lst, &code_len, &total);
    cgps_text_free(&lst);
    if (rc == CGPS_OK)
        rc = cgps_xmem_seal(slot, total);
    if (rc < 0) {
        cgps_xmem_release(slot);
        return rc;
    }
    void (*loop)(uint64_t) = (void (*)(uint64_t))(void *)buf;
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    loop(iterations);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    cgps_xmem_release(slot);
    *seconds = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    *gp_ops = iterations * local.n * (uint64_t)sh->lanes * (uint64_t)sh->nblocks;
    return CGPS_OK;
}
