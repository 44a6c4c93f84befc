/* cpu.c: what this CPU and OS let us run, asked of cpuid and xgetbv once,
 * when the module is loaded (never the compiler's flags: an installed build
 * has no -march).  cpuid and xgetbv trap to the hypervisor on a VM (about
 * 8 us each there), so nothing asks them again: every feature query below
 * reads the answers kept at load. */
#include <stdint.h>

#include "internal.h"

static struct {
    int avx2, avx512, bmi2;
} cpu;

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

/* Runs when the shared object is loaded, before any entry can be called. */
__attribute__((constructor)) static void cpu_detect(void)
{
    unsigned a, b, c, d;
    uint64_t xcr0 = 0;
    if (__get_cpuid(1, &a, &b, &c, &d) && (c & bit_OSXSAVE) && (c & bit_AVX))
        xcr0 = xgetbv0();
    unsigned leaf7 = 0;
    if (__get_cpuid_count(7, 0, &a, &b, &c, &d))
        leaf7 = b;
    cpu.bmi2 = (leaf7 & bit_BMI2) != 0;   /* integer instructions: no OS state */
    cpu.avx2 = (xcr0 & XCR0_AVX) == XCR0_AVX && (leaf7 & bit_AVX2);
    /* F for the integer ops; VL/BW/DQ are what every AVX-512 CPU since
     * Skylake-SP has, and vpmulld on zmm is F. */
    cpu.avx512 = (xcr0 & XCR0_AVX512) == XCR0_AVX512 && (leaf7 & bit_AVX512F);
}
#endif /* not x86-64: no machine-code targets; the interpreter still works */

int cgps_cpu_has_avx2(void) { return cpu.avx2; }
int cgps_cpu_has_avx512(void) { return cpu.avx512; }
int cgps_cpu_has_bmi2(void) { return cpu.bmi2; }

int cgps_target_supported(int target)
{
#if defined(__x86_64__)
    if (!cgps_exec_available())
        return 0;
    switch (target) {
    case CGPS_TARGET_SCALAR: return 1;
    case CGPS_TARGET_AVX2: return cpu.avx2;
    case CGPS_TARGET_AVX512: return cpu.avx512;
    default: return 0;
    }
#else
    (void)target;
    return 0;
#endif
}

int cgps_check_target(int target)
{
    if (target != CGPS_TARGET_SCALAR && target != CGPS_TARGET_AVX2 &&
        target != CGPS_TARGET_AVX512)
        return cgps_fail(CGPS_ERR_ARG, "unknown target %d", target);
    if (!cgps_target_supported(target))
        return cgps_fail(CGPS_ERR_UNSUPPORTED, "%s code cannot run on this machine",
                         target == CGPS_TARGET_SCALAR ? "x86-64"
                         : target == CGPS_TARGET_AVX2 ? "AVX2" : "AVX-512");
    return 0;
}
