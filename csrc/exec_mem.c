/* exec_mem.c: executable memory for generated code, never writable and
 * executable at once (after CPython's Python/jit.c).
 *
 * Policy.  Emitters write code into their own scratch memory and hand the
 * finished bytes over (cgps_xmem_copy_in): the copy goes into a chunk of
 * CHUNK_BYTES mmap'd read-write and NOT executable, packed at the chunk's
 * bump pointer (SLOT_ALIGN, a cache line), so that many programs share a
 * page.  Pages are sealed read+execute with one mprotect for the whole run
 * of programs copied in since the last seal, at the latest just before any
 * of them first runs (cgps_xmem_make_exec).  A sealed page is never made
 * writable again: after a seal, the bump pointer moves to the next page
 * boundary.  Unsealed code is read-write and not executable, so it cannot
 * run by mistake.
 *
 * Why batched: on a VM one mprotect costs microseconds, more than emitting a
 * 256-instruction program; packing programs into pages and sealing many
 * with one call amortises it (benchmarks/bench_backends.py measures it).
 *
 * Memory.  Chunks are not pre-faulted: a page costs memory once code is
 * written to it.  Every page counts the programs on it; when the last goes
 * and the page is sealed (so nothing is ever written there again), the page
 * goes back to the OS (madvise MADV_DONTNEED) while the chunk stays mapped,
 * so one long-lived program pins its own pages, not its chunk.  A chunk is
 * munmap'd when its last program is released and new programs go elsewhere.
 *
 * Threads and fork.  One mutex guards all of it (cffi releases the GIL, so
 * compiles and frees come from several threads); the copy happens under it,
 * so no code is ever half written outside it.  pthread_atfork takes the
 * mutex around fork(), so a child never inherits it held: a forked child can
 * always compile and run.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#include "internal.h"

#define CHUNK_BYTES (64u * 1024u)  /* a chunk: 16 pages of 4 KiB */
#define SLOT_ALIGN 64u             /* each program starts on a cache line */

struct chunk {
    uint8_t *base;
    size_t size;            /* bytes mapped (a multiple of the page size) */
    size_t bump;            /* first free byte */
    size_t sealed_upto;     /* [0, sealed_upto) is read+execute, the rest read-write */
    int refs;               /* live slots */
    int ever_sealed;
    uint32_t *page_refs;    /* live slots touching each page */
};

struct cgps_xslot {
    struct chunk *chunk;
    size_t off;             /* start of the code in the chunk */
    size_t size;            /* bytes */
};

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static struct chunk *open_chunk;    /* where new code goes */
static size_t page_size = 4096;
static int exec_ok;

static size_t round_up(size_t v, size_t a) { return (v + a - 1) / a * a; }

/* ---- at load: can this OS map code at all?  And fork handlers ---- */

static void before_fork(void) { pthread_mutex_lock(&lock); }
static void after_fork(void) { pthread_mutex_unlock(&lock); }

__attribute__((constructor)) static void probe(void)
{
    page_size = (size_t)sysconf(_SC_PAGESIZE);
#if defined(__x86_64__)
    /* SELinux (execmem) or PaX may forbid turning pages executable. */
    void *p = mmap(NULL, page_size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED)
        return;
    ((uint8_t *)p)[0] = 0xC3;  /* ret */
    exec_ok = mprotect(p, page_size, PROT_READ | PROT_EXEC) == 0;
    munmap(p, page_size);
#endif
    pthread_atfork(before_fork, after_fork, after_fork);
}

int cgps_exec_available(void) { return exec_ok; }

/* ---- chunks (called with lock held) ---- */

static int chunk_new(size_t size, struct chunk **out)
{
    struct chunk *c = calloc(1, sizeof *c);
    uint32_t *refs = calloc(size / page_size, sizeof *refs);
    if (!c || !refs) {
        free(c);
        free(refs);
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory for a code chunk");
    }
    /* Read-write, never executable here; pages fault in as code is written. */
    void *p = mmap(NULL, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) {
        int rc = cgps_fail_os("mmap of code memory");
        free(c);
        free(refs);
        return rc;
    }
    c->base = p;
    c->size = size;
    c->page_refs = refs;
    *out = c;
    return CGPS_OK;
}

static void chunk_free(struct chunk *c)
{
    munmap(c->base, c->size);
    free(c->page_refs);
    free(c);
}

/* Seal every byte of c copied in so far: [sealed_upto, bump) rounded out to
 * pages. */
static int chunk_seal(struct chunk *c)
{
    if (c->bump <= c->sealed_upto)
        return CGPS_OK;
    size_t end = round_up(c->bump, page_size);
    if (end > c->size)
        end = c->size;
    /* Do NOT ever leave the memory writable: from here on these pages are
     * read+execute only, and nothing is written to them again. */
    if (mprotect(c->base + c->sealed_upto, end - c->sealed_upto, PROT_READ | PROT_EXEC) != 0)
        return cgps_fail_os("mprotect of code memory to read+execute");
    __atomic_store_n(&c->sealed_upto, end, __ATOMIC_RELEASE);
    c->bump = end;  /* the next program starts on a fresh, writable page */
    c->ever_sealed = 1;
    return CGPS_OK;
}

static void chunk_unref(struct chunk *c)
{
    if (--c->refs > 0)
        return;
    if (c != open_chunk) {
        chunk_free(c);
    } else if (!c->ever_sealed) {
        c->bump = 0;  /* never executable: reuse the pages as they are */
    }
}

/* ---- the API of internal.h ---- */

int cgps_xmem_copy_in(const uint8_t *code, size_t size, cgps_xslot **slot, uint8_t **addr)
{
    if (!code || !slot || !addr)
        return cgps_fail(CGPS_ERR_ARG, "cgps_xmem_copy_in: NULL argument");
    *slot = NULL;
    *addr = NULL;
    if (!exec_ok)
        return cgps_fail(CGPS_ERR_UNSUPPORTED, "this OS does not allow executable memory");
    if (size == 0 || size > ((size_t)1 << 30))
        return cgps_fail(CGPS_ERR_ARG, "cgps_xmem_copy_in: bad size %zu", size);
    cgps_xslot *s = malloc(sizeof *s);
    if (!s)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory for a code slot");

    pthread_mutex_lock(&lock);
    struct chunk *c = open_chunk;
    size_t off = c ? round_up(c->bump, SLOT_ALIGN) : 0;
    if (!c || off + size > c->size) {
        /* Retire the open chunk: seal what is in it now (one call for all its
         * programs). */
        if (c) {
            open_chunk = NULL;
            if (c->refs == 0)
                chunk_free(c);
            else
                chunk_seal(c);  /* a failure shows again at the first run */
        }
        int rc = chunk_new(size > CHUNK_BYTES ? round_up(size, page_size) : CHUNK_BYTES, &c);
        if (rc < 0) {
            pthread_mutex_unlock(&lock);
            free(s);
            return rc;
        }
        open_chunk = c;
        off = 0;
    }
    memcpy(c->base + off, code, size);
    c->bump = off + size;
    c->refs++;
    for (size_t p = off / page_size; p <= (off + size - 1) / page_size; p++)
        c->page_refs[p]++;
    pthread_mutex_unlock(&lock);

    s->chunk = c;
    s->off = off;
    s->size = size;
    *slot = s;
    *addr = c->base + off;
    return CGPS_OK;
}

int cgps_xmem_make_exec(cgps_xslot *slot)
{
    if (!slot)
        return cgps_fail(CGPS_ERR_ARG, "no code to run");
    struct chunk *c = slot->chunk;
    int rc = CGPS_OK;
    pthread_mutex_lock(&lock);
    if (c->sealed_upto < slot->off + slot->size)
        rc = chunk_seal(c);
    pthread_mutex_unlock(&lock);
    return rc;
}

int cgps_xmem_is_exec(const cgps_xslot *slot)
{
    /* sealed_upto only grows, and only after its mprotect returned. */
    return __atomic_load_n(&slot->chunk->sealed_upto, __ATOMIC_ACQUIRE) >=
           slot->off + slot->size;
}

void cgps_xmem_release(cgps_xslot *slot)
{
    if (!slot)
        return;
    pthread_mutex_lock(&lock);
    struct chunk *c = slot->chunk;
    for (size_t p = slot->off / page_size; p <= (slot->off + slot->size - 1) / page_size; p++)
        /* A sealed page nobody uses any more is never written again: give it
         * back (it stays mapped read+execute, as zeros if ever read).  Not
         * when the whole chunk goes now anyway. */
        if (--c->page_refs[p] == 0 && (p + 1) * page_size <= c->sealed_upto &&
            (c->refs > 1 || c == open_chunk))
            madvise(c->base + p * page_size, page_size, MADV_DONTNEED);
    chunk_unref(c);
    pthread_mutex_unlock(&lock);
    free(slot);
}
