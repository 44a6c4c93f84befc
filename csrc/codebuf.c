/* codebuf.c: a bounds-checked byte writer for emitters, and listing text. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

void cgps_cb_byte(cgps_codebuf *cb, uint8_t b)
{
    if (cb->len >= cb->cap) {
        cb->overflow = 1;
        return;
    }
    cb->p[cb->len++] = b;
}

void cgps_cb_bytes(cgps_codebuf *cb, const uint8_t *src, size_t n)
{
    if (n > cb->cap - cb->len) {
        cb->overflow = 1;
        return;
    }
    memcpy(cb->p + cb->len, src, n);
    cb->len += n;
}

void cgps_cb_u32(cgps_codebuf *cb, uint32_t v)
{
    uint8_t b[4] = {(uint8_t)v, (uint8_t)(v >> 8), (uint8_t)(v >> 16), (uint8_t)(v >> 24)};
    cgps_cb_bytes(cb, b, 4);
}

void cgps_text_printf(cgps_text *t, const char *fmt, ...)
{
    if (t->oom)
        return;
    for (;;) {
        size_t room = t->cap - t->len;
        va_list ap;
        va_start(ap, fmt);
        int n = t->s ? vsnprintf(t->s + t->len, room, fmt, ap) : -1;
        va_end(ap);
        if (n >= 0 && (size_t)n < room) {
            t->len += (size_t)n;
            return;
        }
        size_t want = t->cap ? t->cap * 2 : 4096;
        if (n >= 0 && want < t->len + (size_t)n + 1)
            want = t->len + (size_t)n + 1;
        char *s = realloc(t->s, want);
        if (!s) {
            t->oom = 1;
            return;
        }
        t->s = s;
        t->cap = want;
    }
}

void cgps_text_free(cgps_text *t)
{
    free(t->s);
    t->s = NULL;
    t->len = t->cap = 0;
}
