/* limit.c: the machine's limit for the GP instruction mix, per target.
 *
 * The kernel is the back end's own code for 256 GP instructions (same
 * instruction selection, same registers, the constant pool, the masked
 * variable shifts), in a loop with no loads or stores.  The mix is exactly
 * that of a random program in expectation: each of the 8 operators twice in
 * every 16 instructions, once with an immediate and once with a register,
 * in an order drawn from the seed.  The registers are the kernels' choice
 * (x64_emit.c, simd_emit.c), so that no latency can limit it: every
 * instruction updates one of as many accumulators as the register file
 * holds (12 general registers, 14 ymm, 30 zmm) in place, from a register
 * that is never written: more chains than (ports x the longest latency,
 * vpmulld's 10 cycles) needs.  (A program has only 8 registers, so the
 * limit is the machine's, not what 8 registers can reach.)
 * What is left is the processor's throughput for the mix; benchmarks divide
 * a backend's G GP-ops/s by it.  benchmarks/limit_asm.c measures the same
 * mix written by hand in inline assembly, for comparison. */
#include <stdlib.h>
#include <time.h>

#include "internal.h"

#define LIMIT_WORDS CGPS_MAX_WORDS

static uint32_t lcg(uint32_t *s)
{
    *s = *s * 1664525u + 1013904223u;   /* Numerical Recipes */
    return *s;
}

static void limit_words(uint32_t seed, uint32_t *words)
{
    uint32_t s = seed ? seed : 1;
    for (size_t g = 0; g < LIMIT_WORDS; g += 16) {
        int slot[16];   /* a shuffle of the 16 (operator, form) pairs */
        for (int i = 0; i < 16; i++)
            slot[i] = i;
        for (int i = 15; i > 0; i--) {
            int j = (int)((lcg(&s) >> 8) % (uint32_t)(i + 1)), t = slot[i];
            slot[i] = slot[j];
            slot[j] = t;
        }
        for (size_t i = 0; i < 16; i++) {
            size_t j = g + i;
            uint32_t op = (uint32_t)slot[i] % 8, imm = (uint32_t)slot[i] / 8;
            /* rd, rs: 0 (the kernels choose the registers); rt r7 */
            uint32_t x = imm ? (lcg(&s) >> 9) % (CGPS_IMM_MAX + 1) : 7;
            words[j] = op | imm << 9 | x << 10;
        }
    }
}

int cgps_limit(int target, uint64_t iterations, uint32_t seed, double *seconds, uint64_t *gp_ops)
{
    int rc = cgps_check_target(target);
    if (rc < 0)
        return rc;
    if (iterations == 0 || !seconds || !gp_ops)
        return cgps_fail(CGPS_ERR_ARG, "iterations must be > 0 and outputs non-NULL");
    uint32_t words[LIMIT_WORDS];
    limit_words(seed, words);
    uint8_t *image = NULL, *code = NULL;
    size_t size = 0;
    int per_op = 1;
    rc = target == CGPS_TARGET_SCALAR
             ? cgps_x64_limit_kernel(words, LIMIT_WORDS, &image, &size)
             : cgps_simd_limit_kernel(target, words, LIMIT_WORDS, &image, &size, &per_op);
    if (rc < 0)
        return rc;
    cgps_xslot *slot = NULL;
    rc = cgps_xmem_copy_in(image, size, &slot, &code);
    free(image);
    if (rc == CGPS_OK)
        rc = cgps_xmem_make_exec(slot);
    if (rc < 0) {
        cgps_xmem_release(slot);
        return rc;
    }
    void (*loop)(uint64_t) = (void (*)(uint64_t))(void *)code;
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    loop(iterations);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    cgps_xmem_release(slot);
    *seconds = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    *gp_ops = iterations * LIMIT_WORDS * (uint64_t)per_op;
    return CGPS_OK;
}
