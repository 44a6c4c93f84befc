/* analysis.c: effective-code analysis, the backward liveness pass. */
#include "internal.h"

int cgps_effective_mask(const uint32_t *words, size_t n_words, int n_outputs, uint8_t *mask)
{
    if (n_outputs < 1 || n_outputs > CGPS_NREGS)
        return cgps_fail(CGPS_ERR_ARG, "n_outputs must be 1..%d, got %d", CGPS_NREGS, n_outputs);
    if (n_words > CGPS_MAX_WORDS)
        return cgps_fail(CGPS_ERR_ARG, "a program has at most %d instructions, got %zu",
                         CGPS_MAX_WORDS, n_words);
    if (n_words && (!words || !mask))
        return cgps_fail(CGPS_ERR_ARG, "words or mask is NULL");
    unsigned live = (1u << n_outputs) - 1;   /* registers read later */
    for (size_t i = n_words; i-- > 0;) {
        uint32_t w = words[i];
        unsigned rd = 1u << CGPS_RD(w);
        mask[i] = (live & rd) != 0;
        if (!mask[i])
            continue;
        live = (live & ~rd) | 1u << CGPS_RS(w);
        if (!CGPS_IMMFLAG(w))
            live |= 1u << (CGPS_X(w) & 7);
    }
    return CGPS_OK;
}
