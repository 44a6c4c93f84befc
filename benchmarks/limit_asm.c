/* limit_asm.c: the GP instruction mix written by hand in inline assembly, to
 * check cgps.bench.limit (csrc/limit.c) against an independent measurement.
 *
 * The same mix as the limit kernels: in every 16 instructions each of the 8
 * GP operators twice, once with an immediate and once with a register, in
 * the instruction forms the back ends emit (AVX-512: immediates as dword
 * broadcasts {1to16} from memory; AVX2: 32-byte constants from memory;
 * shifts by an immediate as vpslld/vpsrld imm8, by a register as vpand with
 * 31 then vpsllvd/vpsrlvd; scalar: add/sub/imul/xor/or/and with imm32 or a
 * register, shl/shr imm8, BMI2 shlx/shrx).  Here every instruction updates
 * its own accumulator (24 zmm, 14 ymm, 12 general registers) from a
 * register that is never written, so the chains are as many as the
 * registers allow.  Prints "isa G-GP-ops/s" lines: the median of 21 timed
 * runs, as cgps.bench.limit.measure does.
 *
 * Build and run: cc -O2 -o limit_asm benchmarks/limit_asm.c && ./limit_asm
 * (benchmarks/bench_simd.py does it). */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define S(x) #x
#define STR(x) S(x)

/* ---- AVX-512: accumulators zmm0..zmm23, zmm30 the register operand, zmm31 the count ---- */
#define Z(a) "%%zmm" STR(a)
#define G512(a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15) \
    "vpaddd 0(%[k])%{1to16%}, " Z(a0) ", " Z(a0) "\n\t"                            \
    "vpaddd %%zmm30, " Z(a1) ", " Z(a1) "\n\t"                                     \
    "vpsubd 4(%[k])%{1to16%}, " Z(a2) ", " Z(a2) "\n\t"                            \
    "vpsubd %%zmm30, " Z(a3) ", " Z(a3) "\n\t"                                     \
    "vpmulld 8(%[k])%{1to16%}, " Z(a4) ", " Z(a4) "\n\t"                           \
    "vpmulld %%zmm30, " Z(a5) ", " Z(a5) "\n\t"                                    \
    "vpslld $5, " Z(a6) ", " Z(a6) "\n\t"                                          \
    "vpandd 12(%[k])%{1to16%}, %%zmm30, %%zmm31\n\t"                               \
    "vpsllvd %%zmm31, " Z(a7) ", " Z(a7) "\n\t"                                    \
    "vpsrld $7, " Z(a8) ", " Z(a8) "\n\t"                                          \
    "vpandd 12(%[k])%{1to16%}, %%zmm30, %%zmm31\n\t"                               \
    "vpsrlvd %%zmm31, " Z(a9) ", " Z(a9) "\n\t"                                    \
    "vpxord 16(%[k])%{1to16%}, " Z(a10) ", " Z(a10) "\n\t"                         \
    "vpxord %%zmm30, " Z(a11) ", " Z(a11) "\n\t"                                   \
    "vpord 20(%[k])%{1to16%}, " Z(a12) ", " Z(a12) "\n\t"                          \
    "vpord %%zmm30, " Z(a13) ", " Z(a13) "\n\t"                                    \
    "vpandd 24(%[k])%{1to16%}, " Z(a14) ", " Z(a14) "\n\t"                         \
    "vpandd %%zmm30, " Z(a15) ", " Z(a15) "\n\t"
/* 48 instructions touch each of the 24 accumulators twice */
#define B512                                                            \
    G512(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15)          \
    G512(16, 17, 18, 19, 20, 21, 22, 23, 0, 1, 2, 3, 4, 5, 6, 7)        \
    G512(8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23)

static const int32_t KONST[16] __attribute__((aligned(64))) = {
    1234, 77, 4099, 31, 6001, 813, 8191, 0};
/* AVX2: the same constants, a 32-byte vector each (as the emitter's pool) */
static int32_t KONST8[7][8] __attribute__((aligned(64)));

__attribute__((target("avx512f"))) static void loop512(uint64_t n)
{
    __asm__ volatile(
        "vpxord %%zmm30, %%zmm30, %%zmm30\n\t"
        "vpternlogd $0xff, %%zmm30, %%zmm30, %%zmm30\n\t"   /* all ones: operand value */
        "1:\n\t" B512 B512 B512 B512
        "dec %[n]\n\t"
        "jnz 1b\n\t"
        "vzeroupper\n\t"
        : [n] "+r"(n)
        : [k] "r"(KONST)
        : "memory", "cc", "xmm0", "xmm1", "xmm2", "xmm3", "xmm4", "xmm5", "xmm6", "xmm7",
          "xmm8", "xmm9", "xmm10", "xmm11", "xmm12", "xmm13", "xmm14", "xmm15", "xmm16",
          "xmm17", "xmm18", "xmm19", "xmm20", "xmm21", "xmm22", "xmm23", "xmm30", "xmm31");
}
#define OPS512 (4 * 48)

/* ---- AVX2: accumulators ymm0..ymm13, ymm14 the register operand, ymm15 the count ---- */
#define Y(a) "%%ymm" STR(a)
#define G256(a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15) \
    "vpaddd 0(%[k]), " Y(a0) ", " Y(a0) "\n\t"                                     \
    "vpaddd %%ymm14, " Y(a1) ", " Y(a1) "\n\t"                                     \
    "vpsubd 32(%[k]), " Y(a2) ", " Y(a2) "\n\t"                                    \
    "vpsubd %%ymm14, " Y(a3) ", " Y(a3) "\n\t"                                     \
    "vpmulld 64(%[k]), " Y(a4) ", " Y(a4) "\n\t"                                   \
    "vpmulld %%ymm14, " Y(a5) ", " Y(a5) "\n\t"                                    \
    "vpslld $5, " Y(a6) ", " Y(a6) "\n\t"                                          \
    "vpand 96(%[k]), %%ymm14, %%ymm15\n\t"                                         \
    "vpsllvd %%ymm15, " Y(a7) ", " Y(a7) "\n\t"                                    \
    "vpsrld $7, " Y(a8) ", " Y(a8) "\n\t"                                          \
    "vpand 96(%[k]), %%ymm14, %%ymm15\n\t"                                         \
    "vpsrlvd %%ymm15, " Y(a9) ", " Y(a9) "\n\t"                                    \
    "vpxor 128(%[k]), " Y(a10) ", " Y(a10) "\n\t"                                  \
    "vpxor %%ymm14, " Y(a11) ", " Y(a11) "\n\t"                                    \
    "vpor 160(%[k]), " Y(a12) ", " Y(a12) "\n\t"                                   \
    "vpor %%ymm14, " Y(a13) ", " Y(a13) "\n\t"                                     \
    "vpand 192(%[k]), " Y(a14) ", " Y(a14) "\n\t"                                  \
    "vpand %%ymm14, " Y(a15) ", " Y(a15) "\n\t"
/* 112 instructions touch each of the 14 accumulators 8 times */
#define B256                                                     \
    G256(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 0, 1)     \
    G256(2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 0, 1, 2, 3)     \
    G256(4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 0, 1, 2, 3, 4, 5)     \
    G256(6, 7, 8, 9, 10, 11, 12, 13, 0, 1, 2, 3, 4, 5, 6, 7)     \
    G256(8, 9, 10, 11, 12, 13, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9)     \
    G256(10, 11, 12, 13, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11)   \
    G256(12, 13, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13)

static void loop256(uint64_t n)
{
    __asm__ volatile(
        "vpcmpeqd %%ymm14, %%ymm14, %%ymm14\n\t"
        "1:\n\t" B256 B256
        "dec %[n]\n\t"
        "jnz 1b\n\t"
        "vzeroupper\n\t"
        : [n] "+r"(n)
        : [k] "r"(KONST8)
        : "memory", "cc", "xmm0", "xmm1", "xmm2", "xmm3", "xmm4", "xmm5", "xmm6", "xmm7",
          "xmm8", "xmm9", "xmm10", "xmm11", "xmm12", "xmm13", "xmm14", "xmm15");
}
#define OPS256 (2 * 112)

/* ---- scalar: accumulators eax ebx edx esi edi r8d-r11d r13d-r15d, r12d the operand ---- */
#define GS(a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15) \
    "addl $1234, %%" a0 "\n\t"                                                    \
    "addl %%r12d, %%" a1 "\n\t"                                                   \
    "subl $77, %%" a2 "\n\t"                                                      \
    "subl %%r12d, %%" a3 "\n\t"                                                   \
    "imull $4099, %%" a4 ", %%" a4 "\n\t"                                         \
    "imull %%r12d, %%" a5 "\n\t"                                                  \
    "shll $5, %%" a6 "\n\t"                                                       \
    "shlxl %%r12d, %%" a7 ", %%" a7 "\n\t"                                        \
    "shrl $7, %%" a8 "\n\t"                                                       \
    "shrxl %%r12d, %%" a9 ", %%" a9 "\n\t"                                        \
    "xorl $6001, %%" a10 "\n\t"                                                   \
    "xorl %%r12d, %%" a11 "\n\t"                                                  \
    "orl $813, %%" a12 "\n\t"                                                     \
    "orl %%r12d, %%" a13 "\n\t"                                                   \
    "andl $8191, %%" a14 "\n\t"                                                   \
    "andl %%r12d, %%" a15 "\n\t"
#define A0 "eax"
#define A1 "ebx"
#define A2 "edx"
#define A3 "esi"
#define A4 "edi"
#define A5 "r8d"
#define A6 "r9d"
#define A7 "r10d"
#define A8 "r11d"
#define A9 "r13d"
#define A10 "r14d"
#define A11 "r15d"
/* 48 instructions touch each of the 12 accumulators 4 times */
#define BS                                                                       \
    GS(A0, A1, A2, A3, A4, A5, A6, A7, A8, A9, A10, A11, A0, A1, A2, A3)         \
    GS(A4, A5, A6, A7, A8, A9, A10, A11, A0, A1, A2, A3, A4, A5, A6, A7)         \
    GS(A8, A9, A10, A11, A0, A1, A2, A3, A4, A5, A6, A7, A8, A9, A10, A11)

static void loop_scalar(uint64_t n)
{
    __asm__ volatile(
        "movl $3, %%r12d\n\t"
        "1:\n\t" BS BS BS BS
        "dec %[n]\n\t"
        "jnz 1b\n\t"
        : [n] "+c"(n)
        :
        : "memory", "cc", "rax", "rbx", "rdx", "rsi", "rdi", "r8", "r9", "r10", "r11", "r12",
          "r13", "r14", "r15");
}
#define OPS_SCALAR (4 * 48)

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* median of 21 runs of `iters` loops, in G GP-ops/s */
static double measure(void (*loop)(uint64_t), uint64_t iters, double ops_per_iter)
{
    double r[21];
    loop(iters / 10 + 1);   /* warm up */
    for (int i = 0; i < 21; i++) {
        double t0 = now();
        loop(iters);
        r[i] = (double)iters * ops_per_iter / (now() - t0) / 1e9;
    }
    qsort(r, 21, sizeof r[0], cmp);
    return r[10];
}

int main(int argc, char **argv)
{
    for (int i = 0; i < 7; i++)
        for (int j = 0; j < 8; j++)
            KONST8[i][j] = KONST[i];
    const char *only = argc > 1 ? argv[1] : NULL;
    __builtin_cpu_init();
    if (!only || !strcmp(only, "scalar"))
        if (__builtin_cpu_supports("bmi2"))
            printf("scalar %.3f\n", measure(loop_scalar, 16000, OPS_SCALAR));
    if (!only || !strcmp(only, "avx2"))
        if (__builtin_cpu_supports("avx2"))
            printf("avx2 %.3f\n", measure(loop256, 2000, OPS256 * 8.0));
    if (!only || !strcmp(only, "avx512"))
        if (__builtin_cpu_supports("avx512f"))
            printf("avx512 %.3f\n", measure(loop512, 1000, OPS512 * 16.0));
    return 0;
}
