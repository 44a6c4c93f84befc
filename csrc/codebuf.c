/* codebuf.c: listing text (the byte writer is inline, in internal.h). */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

/* Room for n more bytes and the NUL (grows by doubling); 0 when out of memory. */
static int text_reserve(cgps_text *t, size_t n)
{
    if (t->oom)
        return 0;
    if (t->len + n + 1 <= t->cap)
        return 1;
    size_t want = t->cap ? t->cap * 2 : 4096;
    while (want < t->len + n + 1)
        want *= 2;
    char *s = realloc(t->s, want);
    if (!s) {
        t->oom = 1;
        return 0;
    }
    t->s = s;
    t->cap = want;
    return 1;
}

void cgps_text_append(cgps_text *t, const char *s, size_t n)
{
    if (!text_reserve(t, n))
        return;
    memcpy(t->s + t->len, s, n);
    t->len += n;
    t->s[t->len] = 0;
}

void cgps_text_printf(cgps_text *t, const char *fmt, ...)
{
    size_t need = 0;
    while (text_reserve(t, need)) {
        size_t room = t->cap - t->len;
        va_list ap;
        va_start(ap, fmt);
        int n = vsnprintf(t->s + t->len, room, fmt, ap);
        va_end(ap);
        if (n < 0) {  /* an encoding error: nothing sensible to append */
            t->s[t->len] = 0;
            return;
        }
        if ((size_t)n < room) {
            t->len += (size_t)n;
            return;
        }
        need = (size_t)n;
    }
}

void cgps_text_free(cgps_text *t)
{
    free(t->s);
    t->s = NULL;
    t->len = t->cap = 0;
    t->oom = 0;  /* a failed listing may be asked for again */
}
