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
    if (target != CGPS_TARGET_SCALAR && target != CGPS_TARGET_AVX2 &&
        target != CGPS_TARGET_AVX512)
        return cgps_fail(CGPS_ERR_ARG, "unknown target %d", target);
    if (!cgps_target_supported(target))
        return cgps_fail(CGPS_ERR_UNSUPPORTED, "%s code cannot run on this machine",
                         target == CGPS_TARGET_SCALAR ? "x86-64"
                         : target == CGPS_TARGET_AVX2 ? "AVX2" : "AVX-512");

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
