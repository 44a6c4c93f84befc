/* x64_emit.c: PLACEHOLDER until the JIT work lands. */
#include "internal.h"
int cgps_x64_compile(const uint32_t *words, size_t n_words, cgps_fn *fn)
{
    (void)words; (void)n_words; (void)fn;
    return cgps_fail(CGPS_ERR_UNSUPPORTED, "the x86-64 emitter is not implemented yet");
}
int cgps_x64_encode_gp(int op, int hw_rd, int hw_rs, int is_imm, int x, uint8_t *buf, size_t cap)
{
    (void)op; (void)hw_rd; (void)hw_rs; (void)is_imm; (void)x; (void)buf; (void)cap;
    return cgps_fail(CGPS_ERR_UNSUPPORTED, "the x86-64 emitter is not implemented yet");
}
