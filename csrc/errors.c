/* errors.c: thread-local error messages and argument checks. */
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "internal.h"

static _Thread_local char last_msg[512];
static _Thread_local int last_errno;

const char *cgps_last_error(void) { return last_msg; }
int cgps_last_errno(void) { return last_errno; }

int cgps_fail(int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(last_msg, sizeof last_msg, fmt, ap);
    va_end(ap);
    last_errno = 0;
    return code;
}

int cgps_fail_os(const char *what)
{
    int e = errno;
    snprintf(last_msg, sizeof last_msg, "%s: %s", what, strerror(e));
    last_errno = e;
    return CGPS_ERR_OS;
}

int cgps_validate_words(const uint32_t *words, size_t n_words)
{
    if (n_words > CGPS_MAX_WORDS)
        return cgps_fail(CGPS_ERR_ARG, "a program has at most %d instructions, got %zu",
                         CGPS_MAX_WORDS, n_words);
    if (n_words && !words)
        return cgps_fail(CGPS_ERR_ARG, "words is NULL");
    for (size_t i = 0; i < n_words; i++) {
        uint32_t w = words[i];
        if (w >> 23)
            return cgps_fail(CGPS_ERR_WORD,
                             "word %zu (0x%08x): bits 23-31 must be zero", i, w);
        if (!CGPS_IMMFLAG(w) && CGPS_X(w) > 7)
            return cgps_fail(CGPS_ERR_WORD,
                             "word %zu (0x%08x): register operand %d is not r0..r7",
                             i, w, CGPS_X(w));
    }
    return CGPS_OK;
}

int cgps_validate_compile(const uint32_t *words, size_t n_words, int n_inputs,
                          int n_outputs, void *out)
{
    int rc;
    if (!out)
        return cgps_fail(CGPS_ERR_ARG, "out is NULL");
    *(void **)out = NULL;
    if ((rc = cgps_validate_shape(n_inputs, n_outputs)) < 0)
        return rc;
    return cgps_validate_words(words, n_words);
}

int cgps_validate_shape(int n_inputs, int n_outputs)
{
    if (n_inputs < 1 || n_inputs > CGPS_NREGS)
        return cgps_fail(CGPS_ERR_ARG, "n_inputs must be 1..%d, got %d", CGPS_NREGS, n_inputs);
    if (n_outputs < 1 || n_outputs > CGPS_NREGS)
        return cgps_fail(CGPS_ERR_ARG, "n_outputs must be 1..%d, got %d", CGPS_NREGS, n_outputs);
    return CGPS_OK;
}
