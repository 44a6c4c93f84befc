/* internal.h: what the C sources share and Python never sees. */
#ifndef CGPS_INTERNAL_H
#define CGPS_INTERNAL_H

#include <stddef.h>
#include <stdint.h>

#include "cgps.h"

/* ---- instruction word fields (docs/design.md, "The machine") ---- */
#define CGPS_OP(w) ((int)((w) & 7u))
#define CGPS_RD(w) ((int)(((w) >> 3) & 7u))
#define CGPS_RS(w) ((int)(((w) >> 6) & 7u))
#define CGPS_IMMFLAG(w) ((int)(((w) >> 9) & 1u))
#define CGPS_X(w) ((int)(((w) >> 10) & 0x1FFFu))
#define CGPS_IMM_MAX 8191

enum cgps_op { OP_ADD = 0, OP_SUB, OP_MUL, OP_SHL, OP_SHR, OP_XOR, OP_OR, OP_AND };

/* ---- errors.c ---- */
/* Set the thread's error message (printf-style) and return code. */
int cgps_fail(int code, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));
/* Same, for a failed system call: keeps errno and appends strerror. */
int cgps_fail_os(const char *what);
/* 0 if target is a known machine-code target this machine can run, else cgps_fail's code. */
int cgps_check_target(int target);
/* Check every word; on the first bad one fail with CGPS_ERR_WORD naming its
 * index and what is wrong. */
int cgps_validate_words(const uint32_t *words, size_t n_words);
/* Check n_inputs (1..8) and n_outputs (1..8). */
int cgps_validate_shape(int n_inputs, int n_outputs);
/* The checks every compile entry makes: out not NULL (and set to NULL), the
 * shape, the words. */
int cgps_validate_compile(const uint32_t *words, size_t n_words, int n_inputs,
                          int n_outputs, void *out);

/* ---- code buffer: bounds-checked byte writer (codebuf.c) ---- */
typedef struct {
    uint8_t *p;      /* start of the writable area */
    size_t len;      /* bytes written */
    size_t cap;      /* bytes available */
    int overflow;    /* set once a write would pass cap; further writes dropped */
} cgps_codebuf;

/* Inline: an emitter writes thousands of bytes per program. */
static inline void cgps_cb_byte(cgps_codebuf *cb, uint8_t b)
{
    if (__builtin_expect(cb->len >= cb->cap, 0)) {
        cb->overflow = 1;
        return;
    }
    cb->p[cb->len++] = b;
}

static inline void cgps_cb_bytes(cgps_codebuf *cb, const uint8_t *src, size_t n)
{
    if (__builtin_expect(n > cb->cap - cb->len, 0)) {
        cb->overflow = 1;
        return;
    }
    __builtin_memcpy(cb->p + cb->len, src, n);
    cb->len += n;
}

static inline void cgps_cb_u32(cgps_codebuf *cb, uint32_t v)
{
    uint8_t b[4] = {(uint8_t)v, (uint8_t)(v >> 8), (uint8_t)(v >> 16), (uint8_t)(v >> 24)};
    cgps_cb_bytes(cb, b, 4);
}

/* ---- listing: growable text of the emitted instructions (codebuf.c) ---- */
typedef struct {
    char *s;
    size_t len, cap;
    int oom;
} cgps_text;

void cgps_text_append(cgps_text *t, const char *s, size_t n);
void cgps_text_printf(cgps_text *t, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));
void cgps_text_free(cgps_text *t);

/* ---- executable memory (exec_mem.c) ----
 * Emitters write code into their own (plain) memory; cgps_xmem_copy_in
 * copies the finished bytes into pages that are read-write and never
 * executable, shared with other programs; cgps_xmem_make_exec seals them
 * read+execute (never writable again), with every program copied in beside
 * them, in one mprotect.  A runner must check cgps_xmem_is_exec, and else
 * call cgps_xmem_make_exec, before entering the code. */
typedef struct cgps_xslot cgps_xslot;

/* 1 if this OS lets us map pages executable (probed once, at load). */
int cgps_exec_available(void);
int cgps_xmem_copy_in(const uint8_t *code, size_t size, cgps_xslot **slot, uint8_t **addr);
int cgps_xmem_make_exec(cgps_xslot *slot);
int cgps_xmem_is_exec(const cgps_xslot *slot);
void cgps_xmem_release(cgps_xslot *slot);

/* ---- compiled programs ---- */
typedef int (*cgps_runner)(cgps_fn *fn, const int32_t *x, int32_t *y,
                           size_t n_cases);
/* Cases [start, start + count) of c (start a multiple of CGPS_CASES_PAD)
 * into y, count x n_outputs row-major; the code is sealed already. */
typedef void (*cgps_cases_runner)(cgps_fn *fn, const cgps_cases *c, size_t start,
                                  size_t count, int32_t *y);

struct cgps_fn {
    int target;
    int n_inputs, n_outputs;
    size_t n_words;
    void *entry;            /* the generated code's entry point */
    cgps_runner run;        /* the target's calling convention around entry */
    cgps_cases_runner run_cases;   /* the same on prepared cases (NULL: cannot run) */
    cgps_xslot *slot;       /* the memory holding the code */
    const uint8_t *code;
    size_t code_size;
    cgps_text listing;      /* built on request by render_listing */
    /* Emit the program again with the listing on and check the bytes are
     * the same (text costs far more than bytes, so compiles skip it). */
    int (*render_listing)(cgps_fn *fn);
    void *aux;              /* target-private data, freed with free() */
};

/* A zeroed cgps_fn with its shape set (fn.c); NULL when out of memory. */
cgps_fn *cgps_fn_new(int target, int n_inputs, int n_outputs, size_t n_words);

/* Target back ends: fill fn (entry, run, slot, code, code_size, listing). */
int cgps_x64_compile(const uint32_t *words, size_t n_words, cgps_fn *fn);
int cgps_simd_compile(const uint32_t *words, size_t n_words, cgps_fn *fn);
/* Emit-only vector code into plain heap memory (fn->aux), for inspection. */
int cgps_simd_emit_plain(const uint32_t *words, size_t n_words, cgps_fn *fn);

/* The limit kernels (limit.c runs them): a loop of `iterations` (its one
 * argument) over the words in the back end's instruction forms, emitted
 * into a new malloc'd *image of *size bytes (plain memory: limit.c copies it
 * into code memory).  A vector kernel does *cases_per_op cases per GP
 * instruction (lanes x blocks). */
int cgps_x64_limit_kernel(const uint32_t *words, size_t n_words, uint8_t **image, size_t *size);
int cgps_simd_limit_kernel(int target, const uint32_t *words, size_t n_words, uint8_t **image,
                           size_t *size, int *cases_per_op);

/* cpu.c: features detected once, when the module loads */
int cgps_cpu_has_avx2(void);
int cgps_cpu_has_avx512(void);   /* avx512f + OS zmm state */
int cgps_cpu_has_bmi2(void);     /* shlx/shrx */

#endif
