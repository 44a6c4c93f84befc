/* fn.c: the target-independent life of a compiled program: made (every
 * cgps_fn is allocated here), run, freed.  Calls go one way: fn.c calls the
 * emitters (x64_emit.c, simd_emit.c), which never call back into it. */
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

cgps_fn *cgps_fn_new(int target, int n_inputs, int n_outputs, size_t n_words)
{
    cgps_fn *fn = calloc(1, sizeof *fn);
    if (fn) {
        fn->target = target;
        fn->n_inputs = n_inputs;
        fn->n_outputs = n_outputs;
        fn->n_words = n_words;
    }
    return fn;
}

int cgps_compile(const uint32_t *words, size_t n_words, int n_inputs,
                 int n_outputs, int target, cgps_fn **out)
{
    int rc = cgps_validate_compile(words, n_words, n_inputs, n_outputs, out);
    if (rc < 0)
        return rc;
    rc = cgps_check_target(target);
    if (rc < 0)
        return rc;

    cgps_fn *fn = cgps_fn_new(target, n_inputs, n_outputs, n_words);
    if (!fn)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory");
    rc = target == CGPS_TARGET_SCALAR ? cgps_x64_compile(words, n_words, fn)
                                      : cgps_simd_compile(words, n_words, fn);
    if (rc < 0) {
        cgps_fn_free(fn);
        return rc;
    }
    *out = fn;
    return CGPS_OK;
}

int cgps_simd_emit_only(const uint32_t *words, size_t n_words, int n_inputs, int n_outputs,
                        int target, cgps_fn **out)
{
    int rc = cgps_validate_compile(words, n_words, n_inputs, n_outputs, out);
    if (rc < 0)
        return rc;
    if (target != CGPS_TARGET_AVX2 && target != CGPS_TARGET_AVX512)
        return cgps_fail(CGPS_ERR_ARG, "simd: unknown target %d", target);
    cgps_fn *fn = cgps_fn_new(target, n_inputs, n_outputs, n_words);
    if (!fn)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory");
    if ((rc = cgps_simd_emit_plain(words, n_words, fn)) < 0) {
        cgps_fn_free(fn);
        return rc;
    }
    *out = fn;
    return CGPS_OK;
}

static _Thread_local int last_code;

int cgps_last_code(void) { return last_code; }

cgps_fn *cgps_compile_fn(const uint32_t *words, size_t n_words, int n_inputs, int n_outputs,
                         int target)
{
    cgps_fn *fn;
    last_code = cgps_compile(words, n_words, n_inputs, n_outputs, target, &fn);
    return last_code < 0 ? NULL : fn;
}

void cgps_fn_free(cgps_fn *fn)
{
    if (!fn)
        return;
    if (fn->slot)
        cgps_xmem_release(fn->slot);
    cgps_text_free(&fn->listing);
    free(fn->aux);
    free(fn);
}

int cgps_run(cgps_fn *fn, const int32_t *x, int32_t *y, size_t n_cases)
{
    if (!fn)
        return cgps_fail(CGPS_ERR_ARG, "fn is NULL");
    if (n_cases == 0)
        return CGPS_OK;
    if (!x || !y)
        return cgps_fail(CGPS_ERR_ARG, "x or y is NULL");
    return fn->run(fn, x, y, n_cases);
}

/* ---- prepared cases, many programs per call ---- */

static int check_cases(const cgps_cases *c, int n_inputs)
{
    if (!c || !c->rows)
        return cgps_fail(CGPS_ERR_ARG, "cases or their rows are NULL");
    if (c->k != n_inputs)
        return cgps_fail(CGPS_ERR_ARG, "the cases have %d inputs, the program %d", c->k,
                         n_inputs);
    return CGPS_OK;
}

/* Ready to run fns[0..n) on c: one shape, a runner, sealed (a seal covers
 * every program copied in beside it, so most of these find it done). */
static int prepare_many(cgps_fn *const *fns, size_t n, const cgps_cases *c)
{
    if (n && !fns)
        return cgps_fail(CGPS_ERR_ARG, "fns is NULL");
    for (size_t i = 0; i < n; i++) {
        const cgps_fn *f = fns[i];
        if (!f)
            return cgps_fail(CGPS_ERR_ARG, "program %zu is NULL", i);
        if (!f->run_cases)
            return cgps_fail(CGPS_ERR_UNSUPPORTED, "program %zu was emitted for inspection "
                             "only", i);
        if (f->n_inputs != fns[0]->n_inputs || f->n_outputs != fns[0]->n_outputs)
            return cgps_fail(CGPS_ERR_ARG, "program %zu has shape %d -> %d, program 0 %d -> %d",
                             i, f->n_inputs, f->n_outputs, fns[0]->n_inputs,
                             fns[0]->n_outputs);
        int rc = check_cases(c, f->n_inputs);
        if (rc == CGPS_OK && !cgps_xmem_is_exec(f->slot))
            rc = cgps_xmem_make_exec(f->slot);
        if (rc < 0)
            return rc;
    }
    return CGPS_OK;
}

int cgps_run_cases(cgps_fn *fn, const cgps_cases *c, int32_t *y)
{
    if (!fn)
        return cgps_fail(CGPS_ERR_ARG, "fn is NULL");
    int rc = prepare_many(&fn, 1, c);
    if (rc < 0)
        return rc;
    if (c->n && !y)
        return cgps_fail(CGPS_ERR_ARG, "y is NULL");
    fn->run_cases(fn, c, 0, c->n, y);
    return CGPS_OK;
}

int cgps_batch_run(cgps_fn *const *fns, size_t n_fns, const cgps_cases *c, int32_t *y)
{
    int rc = prepare_many(fns, n_fns, c);
    if (rc < 0)
        return rc;
    if (n_fns && c->n && !y)
        return cgps_fail(CGPS_ERR_ARG, "y is NULL");
    const size_t per = c->n * (n_fns ? (size_t)fns[0]->n_outputs : 0);
    for (size_t i = 0; i < n_fns; i++)
        fns[i]->run_cases(fns[i], c, 0, c->n, y + i * per);
    return CGPS_OK;
}

/* sum |y[i] - t[i]| exactly.  A term max(y, t) - min(y, t) is < 2^32, so it
 * is exact in uint32 arithmetic; terms are summed in uint64 lanes.  Built
 * for the widest vectors the CPU has, chosen at run time (as in interp.c). */
static uint64_t abs_err_base(const int32_t *y, const int32_t *t, size_t n)
{
    uint64_t s = 0;
    for (size_t i = 0; i < n; i++)
        s += y[i] > t[i] ? (uint32_t)y[i] - (uint32_t)t[i] : (uint32_t)t[i] - (uint32_t)y[i];
    return s;
}

#if defined(__x86_64__)
#include <immintrin.h>

__attribute__((target("avx2"))) static uint64_t abs_err_avx2(const int32_t *y, const int32_t *t,
                                                             size_t n)
{
    const __m256i zero = _mm256_setzero_si256();
    __m256i acc = zero;
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
        __m256i a = _mm256_loadu_si256((const __m256i *)(y + i));
        __m256i b = _mm256_loadu_si256((const __m256i *)(t + i));
        __m256i d = _mm256_sub_epi32(_mm256_max_epi32(a, b), _mm256_min_epi32(a, b));
        acc = _mm256_add_epi64(acc, _mm256_unpacklo_epi32(d, zero));   /* zero-extend */
        acc = _mm256_add_epi64(acc, _mm256_unpackhi_epi32(d, zero));
    }
    uint64_t lane[4];
    _mm256_storeu_si256((__m256i *)lane, acc);
    return lane[0] + lane[1] + lane[2] + lane[3] + abs_err_base(y + i, t + i, n - i);
}

__attribute__((target("avx512f"))) static uint64_t abs_err_avx512(const int32_t *y,
                                                                  const int32_t *t, size_t n)
{
    const __m512i zero = _mm512_setzero_si512();
    __m512i acc = zero;
    size_t i = 0;
    for (; i + 16 <= n; i += 16) {
        __m512i a = _mm512_loadu_si512((const void *)(y + i));
        __m512i b = _mm512_loadu_si512((const void *)(t + i));
        __m512i d = _mm512_sub_epi32(_mm512_max_epi32(a, b), _mm512_min_epi32(a, b));
        acc = _mm512_add_epi64(acc, _mm512_unpacklo_epi32(d, zero));   /* zero-extend */
        acc = _mm512_add_epi64(acc, _mm512_unpackhi_epi32(d, zero));
    }
    return (uint64_t)_mm512_reduce_add_epi64(acc) + abs_err_base(y + i, t + i, n - i);
}
#endif

/* Cases per piece of the error pass: its outputs stay in L1. */
#define ERR_CHUNK (10 * CGPS_CASES_PAD)

int cgps_batch_error(cgps_fn *const *fns, size_t n_fns, const cgps_cases *c,
                     const int32_t *target, uint64_t *err)
{
    int rc = prepare_many(fns, n_fns, c);
    if (rc < 0)
        return rc;
    if (!n_fns)
        return CGPS_OK;
    const size_t m = (size_t)fns[0]->n_outputs;
    if ((c->n && !target) || !err)
        return cgps_fail(CGPS_ERR_ARG, "target or err is NULL");
    if (c->n * m >= ((uint64_t)1 << 32) || c->n >= ((uint64_t)1 << 32))
        return cgps_fail(CGPS_ERR_ARG, "%zu cases x %zu outputs: the error sum could pass "
                         "2^64; use fewer than 2^32 values", c->n, m);
    uint64_t (*sum)(const int32_t *, const int32_t *, size_t) = abs_err_base;
#if defined(__x86_64__)
    sum = cgps_cpu_has_avx512() ? abs_err_avx512 : cgps_cpu_has_avx2() ? abs_err_avx2
                                                                         : abs_err_base;
#endif
    int32_t y[ERR_CHUNK * CGPS_NREGS];
    for (size_t i = 0; i < n_fns; i++) {
        uint64_t s = 0;
        for (size_t start = 0; start < c->n; start += ERR_CHUNK) {
            size_t cnt = c->n - start < ERR_CHUNK ? c->n - start : ERR_CHUNK;
            fns[i]->run_cases(fns[i], c, start, cnt, y);
            s += sum(y, target + start * m, cnt * m);
        }
        err[i] = s;
    }
    return CGPS_OK;
}

const uint8_t *cgps_fn_code(const cgps_fn *fn, size_t *size)
{
    if (size)
        *size = fn ? fn->code_size : 0;
    return fn ? fn->code : NULL;
}

uintptr_t cgps_fn_address(const cgps_fn *fn) { return fn ? (uintptr_t)fn->code : 0; }

/* Two threads may ask for the same listing at once (cffi drops the GIL). */
static pthread_mutex_t listing_lock = PTHREAD_MUTEX_INITIALIZER;

/* Never fork while another thread holds it: a child could not list. */
static void before_fork(void) { pthread_mutex_lock(&listing_lock); }
static void after_fork(void) { pthread_mutex_unlock(&listing_lock); }
__attribute__((constructor)) static void fork_handlers(void)
{
    pthread_atfork(before_fork, after_fork, after_fork);
}

int cgps_fn_render_listing(cgps_fn *fn)
{
    if (!fn)
        return cgps_fail(CGPS_ERR_ARG, "fn is NULL");
    int rc = CGPS_OK;
    pthread_mutex_lock(&listing_lock);
    if (!fn->listing.s && fn->render_listing) {
        rc = fn->render_listing(fn);
        if (rc == CGPS_OK && fn->listing.oom)
            rc = cgps_fail(CGPS_ERR_NOMEM, "out of memory for the listing");
        if (rc < 0)   /* leave no half listing behind */
            cgps_text_free(&fn->listing);
    }
    pthread_mutex_unlock(&listing_lock);
    return rc;
}

const char *cgps_fn_listing(cgps_fn *fn)
{
    if (fn && cgps_fn_render_listing(fn) < 0)
        return "";
    return fn && fn->listing.s ? fn->listing.s : "";
}

/* ---- benchmark support: many compiles in one call ---- */

#define COMPILE_MANY_MAX_BATCH 1024

int cgps_x64_compile_many(const uint32_t *words, size_t n_words, int n_inputs, int n_outputs,
                          size_t count, size_t batch)
{
    cgps_fn *fns[COMPILE_MANY_MAX_BATCH];
    if (batch < 1 || batch > COMPILE_MANY_MAX_BATCH)
        return cgps_fail(CGPS_ERR_ARG, "batch must be 1..%d, got %zu", COMPILE_MANY_MAX_BATCH,
                         batch);
    for (size_t done = 0; done < count;) {
        size_t b = count - done < batch ? count - done : batch, made = 0;
        int rc = CGPS_OK;
        for (; made < b && rc == CGPS_OK; made++)
            rc = cgps_compile(words, n_words, n_inputs, n_outputs, CGPS_TARGET_SCALAR, &fns[made]);
        if (rc < 0)
            made--;  /* the failed one holds nothing */
        /* seal as a first run would: one mprotect covers the batch */
        for (size_t i = 0; i < made && rc == CGPS_OK; i++)
            if (!cgps_xmem_is_exec(fns[i]->slot))
                rc = cgps_xmem_make_exec(fns[i]->slot);
        for (size_t i = 0; i < made; i++)
            cgps_fn_free(fns[i]);
        if (rc < 0)
            return rc;
        done += b;
    }
    return CGPS_OK;
}
