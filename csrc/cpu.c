/* cpu.c: what this CPU and OS let us run, asked of cpuid and xgetbv at run
 * time (never the compiler's flags: an installed build has no -march). */
#include <stdint.h>

#include "internal.h"

#if defined(__x86_64__)
#include <cpuid.h>

static uint64_t xgetbv0(void)
{
    uint32_t lo, hi;
    __asm__ volatile("xgetbv" : "=a"(lo), "=d"(hi) : "c"(0));
    return ((uint64_t)hi << 32) | lo;
}

/* XCR0 bits the OS must save: SSE (1), AVX (2); AVX-512 adds opmask (5),
 * ZMM_Hi256 (6), Hi16_ZMM (7). */
#define XCR0_AVX 0x6u
#define XCR0_AVX512 0xE6u

static int os_saves(uint64_t mask)
{
    unsigned a, b, c, d;
    if (!__get_cpuid(1, &a, &b, &c, &d))
        return 0;
    if (!(c & bit_OSXSAVE) || !(c & bit_AVX))
        return 0;
    return (xgetbv0() & mask) == mask;
}

/* cpuid leaf 7's feature bits (ebx) when the OS saves the state in `xcr0`,
 * else 0. */
static unsigned leaf7_ebx(uint64_t xcr0)
{
    unsigned a, b, c, d;
    if (!os_saves(xcr0))
        return 0;
    if (!__get_cpuid_count(7, 0, &a, &b, &c, &d))
        return 0;
    return b;
}

int cgps_cpu_has_avx2(void) { return (leaf7_ebx(XCR0_AVX) & bit_AVX2) != 0; }

/* F for the integer ops; VL/BW/DQ are what every AVX-512 CPU since
 * Skylake-SP has, and vpmulld on zmm is F. */
int cgps_cpu_has_avx512(void) { return (leaf7_ebx(XCR0_AVX512) & bit_AVX512F) != 0; }

int cgps_target_supported(int target)
{
    if (!cgps_exec_available())
        return 0;
    switch (target) {
    case CGPS_TARGET_SCALAR: return 1;
    case CGPS_TARGET_AVX2: return cgps_cpu_has_avx2();
    case CGPS_TARGET_AVX512: return cgps_cpu_has_avx512();
    default: return 0;
    }
}

#else /* not x86-64: no machine-code targets; the interpreter still works */

int cgps_cpu_has_avx2(void) { return 0; }
int cgps_cpu_has_avx512(void) { return 0; }
int cgps_target_supported(int target) { (void)target; return 0; }

#endif
