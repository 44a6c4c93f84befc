/* simd_emit.c: PLACEHOLDER until the SIMD work lands. */
#include "internal.h"
int cgps_simd_compile(const uint32_t *words, size_t n_words, cgps_fn *fn)
{
    (void)words; (void)n_words; (void)fn;
    return cgps_fail(CGPS_ERR_UNSUPPORTED, "the SIMD emitter is not implemented yet");
}
