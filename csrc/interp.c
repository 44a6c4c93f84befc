/* interp.c: PLACEHOLDER until the interpreter work lands. */
#include "internal.h"
int cgps_interp_run(const uint32_t *words, size_t n_words, int n_inputs, int n_outputs,
                    const int32_t *x, int32_t *y, size_t n_cases)
{
    (void)words; (void)n_words; (void)n_inputs; (void)n_outputs; (void)x; (void)y; (void)n_cases;
    return cgps_fail(CGPS_ERR_UNSUPPORTED, "the C interpreter is not implemented yet");
}
const char *cgps_interp_variant(void) { return "none"; }
