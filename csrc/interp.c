/* interp.c: the C interpreter, applying each instruction to a block of cases.
 *
 * A call decodes the program once, then walks the cases in blocks of
 * INTERP_BLOCK: the block's registers are eight column arrays (register r,
 * case c at regs[r][c]) filled from the row-major input, every instruction is
 * applied to all of them with a loop over vectors, and r0..r(m-1) go back
 * row-major.  One instruction then costs one loop over a few vectors rather
 * than one dispatch per case: a strong interpreter, so that comparing it
 * with generated code is honest.
 *
 * The vector loops are written with GCC vector types and compiled several
 * times with different target attributes (AVX-512, AVX2, the x86-64
 * baseline SSE2); the installed build has no -march, so the variant is
 * chosen at run time from cpu.c (cpuid + the OS's saved state) and reported
 * by cgps_interp_variant().
 */
#include <stdlib.h>
#include <string.h>

#include "internal.h"

/* Cases per block: 8 registers x 1024 x 4 bytes = 32 KiB, Zen 1's whole L1
 * data cache; measured on that CPU (256 random instructions x 16384 cases,
 * best of 200): 512 cases 6.4, 1024 cases 6.5 G GP-ops/s with the loops
 * unrolled 4 times, 6.5 and 6.6 unrolled 8 times. */
#define INTERP_BLOCK 1024

/* The caller's arrays may be unaligned (numpy views at any byte offset):
 * read and write them through a type that says so, never as uint32_t *. */
typedef uint32_t u32_any __attribute__((aligned(1)));

/* One decoded instruction. */
typedef struct {
    uint8_t op, rd, rs, imm;
    uint32_t x;   /* immediate, or rt */
} dins;

typedef void (*block_fn)(const dins *ins, size_t n_ins, uint32_t (*regs)[INTERP_BLOCK],
                         size_t n_vec);

/* The body of one variant: V is a vector of VB bytes of uint32 (unsigned,
 * so >> is logical and + - * wrap).  With d possibly equal to a or b, every
 * iteration loads before it stores the same index, which is all the
 * semantics needs. */
#define INTERP_VARIANT(NAME, VB, ATTR)                                                   \
    typedef uint32_t NAME##_v __attribute__((vector_size(VB)));                          \
    ATTR static void NAME##_block(const dins *ins, size_t n_ins,                         \
                                  uint32_t (*regs)[INTERP_BLOCK], size_t n_vec)         \
    {                                                                                    \
        for (size_t i = 0; i < n_ins; i++) {                                             \
            NAME##_v *d = (NAME##_v *)regs[ins[i].rd];                                   \
            const NAME##_v *a = (const NAME##_v *)regs[ins[i].rs];                       \
            if (ins[i].imm) {                                                            \
                const uint32_t c = ins[i].x;                                             \
                switch (ins[i].op) {                                                     \
                case OP_ADD: _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] + c; break;  \
                case OP_SUB: _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] - c; break;  \
                case OP_MUL: _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] * c; break;  \
                case OP_SHL: _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] << (c & 31); break; \
                case OP_SHR: _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] >> (c & 31); break; \
                case OP_XOR: _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] ^ c; break;  \
                case OP_OR:  _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] | c; break;  \
                default:     _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] & c; break;  \
                }                                                                        \
            } else {                                                                     \
                const NAME##_v *b = (const NAME##_v *)regs[ins[i].x];                    \
                switch (ins[i].op) {                                                     \
                case OP_ADD: _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] + b[j]; break; \
                case OP_SUB: _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] - b[j]; break; \
                case OP_MUL: _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] * b[j]; break; \
                case OP_SHL: _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] << (b[j] & 31); break; \
                case OP_SHR: _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] >> (b[j] & 31); break; \
                case OP_XOR: _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] ^ b[j]; break; \
                case OP_OR:  _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] | b[j]; break; \
                default:     _Pragma("GCC unroll 8") for (size_t j = 0; j < n_vec; j++) d[j] = a[j] & b[j]; break; \
                }                                                                        \
            }                                                                            \
        }                                                                                \
    }

#if defined(__x86_64__)
INTERP_VARIANT(avx512, 64, __attribute__((target("avx512f"))))
INTERP_VARIANT(avx2, 32, __attribute__((target("avx2"))))
INTERP_VARIANT(sse2, 16, )
#else
INTERP_VARIANT(generic, 16, )
#endif

/* Which variant runs, and the lanes of its vector (the block is processed in
 * whole vectors). */
static struct variant {
    const char *name;
    block_fn fn;
    size_t lanes;
} chosen;

static const struct variant *pick(void)
{
    if (!__atomic_load_n(&chosen.fn, __ATOMIC_ACQUIRE)) {
        struct variant v;
#if defined(__x86_64__)
        if (cgps_cpu_has_avx512())
            v = (struct variant){"avx512", avx512_block, 16};
        else if (cgps_cpu_has_avx2())
            v = (struct variant){"avx2", avx2_block, 8};
        else
            v = (struct variant){"sse2", sse2_block, 4};
#else
        v = (struct variant){"generic", generic_block, 4};
#endif
        /* Several threads may race here; they all compute the same answer. */
        chosen.name = v.name;
        chosen.lanes = v.lanes;
        __atomic_store_n(&chosen.fn, v.fn, __ATOMIC_RELEASE);
    }
    return &chosen;
}

const char *cgps_interp_variant(void) { return pick()->name; }

int cgps_interp_run(const uint32_t *words, size_t n_words, int n_inputs, int n_outputs,
                    const int32_t *x, int32_t *y, size_t n_cases)
{
    int rc;
    if ((rc = cgps_validate_shape(n_inputs, n_outputs)) < 0)
        return rc;
    if ((rc = cgps_validate_words(words, n_words)) < 0)
        return rc;
    if (n_cases == 0)
        return CGPS_OK;
    if (!x || !y)
        return cgps_fail(CGPS_ERR_ARG, "x or y is NULL");

    const struct variant *v = pick();
    dins ins[CGPS_MAX_WORDS];
    for (size_t i = 0; i < n_words; i++) {
        uint32_t w = words[i];
        ins[i] = (dins){(uint8_t)CGPS_OP(w), (uint8_t)CGPS_RD(w), (uint8_t)CGPS_RS(w),
                        (uint8_t)CGPS_IMMFLAG(w), (uint32_t)CGPS_X(w)};
    }

    /* 32 KiB of registers per thread, aligned for the widest vector. */
    static _Thread_local uint32_t regs[CGPS_NREGS][INTERP_BLOCK] __attribute__((aligned(64)));
    const size_t k = (size_t)n_inputs, m = (size_t)n_outputs;
    const u32_any *xu = (const u32_any *)x;
    u32_any *yu = (u32_any *)y;

    for (size_t base = 0; base < n_cases; base += INTERP_BLOCK) {
        size_t nb = n_cases - base < INTERP_BLOCK ? n_cases - base : INTERP_BLOCK;
        size_t n_vec = (nb + v->lanes - 1) / v->lanes;
        size_t width = n_vec * v->lanes;   /* lanes computed, nb of them real */
        const u32_any *row = xu + base * k;
        for (size_t c = 0; c < nb; c++)
            for (size_t r = 0; r < k; r++)
                regs[r][c] = row[c * k + r];
        for (size_t r = 0; r < k; r++)   /* the padding lanes of a tail: defined values */
            for (size_t c = nb; c < width; c++)
                regs[r][c] = 0;
        for (size_t r = k; r < CGPS_NREGS; r++)
            memset(regs[r], 0, width * sizeof regs[r][0]);
        v->fn(ins, n_words, regs, n_vec);
        u32_any *out = yu + base * m;
        for (size_t c = 0; c < nb; c++)
            for (size_t r = 0; r < m; r++)
                out[c * m + r] = regs[r][c];
    }
    return CGPS_OK;
}
