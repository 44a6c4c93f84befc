/* exec_mem.c: executable memory for generated code, never writable and
 * executable at once (after CPython's Python/jit.c).
 *
 * Policy.  Code is carved out of chunks of CHUNK_BYTES, mmap'd read-write and
 * pre-faulted.  A reservation takes max_bytes at the chunk's bump pointer
 * (SLOT_ALIGN, a cache line); when its writer is done (cgps_xmem_finish) the slot
 * shrinks to what was used and the next program is packed right after it, on
 * the same page.  Pages are sealed read+execute with one mprotect for the
 * whole run of finished slots, at the latest just before any of them first
 * runs (cgps_xmem_make_exec), or eagerly with cgps_xmem_seal.  A sealed page
 * is never made writable again: after a seal, the bump pointer moves to the
 * next page boundary.  Unsealed code is read-write and NOT executable, so it
 * cannot run by mistake.
 *
 * Why batched: on this kind of machine (a VM on Zen 1) one mprotect costs
 * about 1.7 us and one page fault about 2 us, more than emitting a
 * 256-instruction program; packing programs into pages and sealing many with
 * one call amortises both (benchmarks/bench_backends.py measures it).
 *
 * Life: every slot holds a reference on its chunk; a chunk is munmap'd when
 * its last slot is released and it is no longer the chunk that new
 * reservations go to.  If the open chunk empties before any of its pages was
 * ever sealed, its pages are reused from the start (they were never
 * executable).  One mutex guards all of it (cffi releases the GIL, so compiles
 * and frees can come from several threads); a seal waits (condition variable)
 * while another thread is still writing into the same chunk.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#include "internal.h"

#ifndef MAP_POPULATE  /* Linux only: elsewhere pages fault in as they are written */
#define MAP_POPULATE 0
#endif

#define CHUNK_BYTES (64u * 1024u)  /* a chunk: 16 pages of 4 KiB */
#define SLOT_ALIGN 64u             /* each program starts on a cache line */

struct chunk {
    uint8_t *base;
    size_t size;            /* bytes mapped (a multiple of the page size) */
    size_t bump;            /* first free byte */
    size_t sealed_upto;     /* [0, sealed_upto) is read+execute, the rest read-write */
    int refs;               /* live slots (finished or being written) */
    int writers;            /* reservations not finished yet */
    int ever_sealed;
};

struct cgps_xslot {
    struct chunk *chunk;
    size_t off;             /* start of the code in the chunk */
    size_t size;            /* reserved, then used */
    int finished;
};

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static pthread_cond_t writers_done = PTHREAD_COND_INITIALIZER;
static struct chunk *open_chunk;    /* where new reservations go */
static size_t page_size;

static size_t round_up(size_t v, size_t a) { return (v + a - 1) / a * a; }

/* ---- probing: can this OS map code at all? ---- */

static pthread_once_t probe_once = PTHREAD_ONCE_INIT;
static int exec_ok;

static void probe(void)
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
}

int cgps_exec_available(void)
{
    pthread_once(&probe_once, probe);
    return exec_ok;
}

/* ---- chunks (called with lock held) ---- */

static int chunk_new(size_t size, struct chunk **out)
{
    struct chunk *c = calloc(1, sizeof *c);
    if (!c)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory for a code chunk");
    /* Read-write, never executable here.  Pre-faulted: one populate is about
     * half the cost of faulting the pages one by one. */
    void *p = mmap(NULL, size, PROT_READ | PROT_WRITE,
                   MAP_PRIVATE | MAP_ANONYMOUS | MAP_POPULATE, -1, 0);
    if (p == MAP_FAILED) {
        int rc = cgps_fail_os("mmap of code memory");
        free(c);
        return rc;
    }
    c->base = p;
    c->size = size;
    *out = c;
    return CGPS_OK;
}

static void chunk_free(struct chunk *c)
{
    munmap(c->base, c->size);
    free(c);
}

/* Seal every finished byte of c: [sealed_upto, bump) rounded out to pages.
 * Waits until no other thread writes into c, so that no page being written
 * turns read-only under its writer. */
static int chunk_seal(struct chunk *c)
{
    while (c->writers > 0)
        pthread_cond_wait(&writers_done, &lock);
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
    } else if (!c->ever_sealed && c->writers == 0) {
        c->bump = 0;  /* never executable: reuse the pages as they are */
    }
}

/* ---- the API of internal.h ---- */

int cgps_xmem_reserve(size_t max_bytes, uint8_t **write_ptr, cgps_xslot **slot)
{
    if (!write_ptr || !slot)
        return cgps_fail(CGPS_ERR_ARG, "cgps_xmem_reserve: NULL argument");
    *write_ptr = NULL;
    *slot = NULL;
    if (!cgps_exec_available())
        return cgps_fail(CGPS_ERR_UNSUPPORTED, "this OS does not allow executable memory");
    if (max_bytes == 0 || max_bytes > ((size_t)1 << 30))
        return cgps_fail(CGPS_ERR_ARG, "cgps_xmem_reserve: bad size %zu", max_bytes);
    cgps_xslot *s = malloc(sizeof *s);
    if (!s)
        return cgps_fail(CGPS_ERR_NOMEM, "out of memory for a code slot");

    pthread_mutex_lock(&lock);
    struct chunk *c = open_chunk;
    size_t off = c ? round_up(c->bump, SLOT_ALIGN) : 0;
    if (!c || off + max_bytes > c->size) {
        /* Retire the open chunk: seal what is finished in it now (one call
         * for all its programs) if nobody writes in it, else at first run. */
        if (c) {
            open_chunk = NULL;
            if (c->refs == 0)
                chunk_free(c);
            else if (c->writers == 0)
                chunk_seal(c);  /* a failure shows again at the first run */
        }
        int rc = chunk_new(max_bytes > CHUNK_BYTES ? round_up(max_bytes, page_size) : CHUNK_BYTES,
                           &c);
        if (rc < 0) {
            pthread_mutex_unlock(&lock);
            free(s);
            return rc;
        }
        open_chunk = c;
        off = 0;
    }
    c->bump = off + max_bytes;
    c->refs++;
    c->writers++;
    pthread_mutex_unlock(&lock);

    s->chunk = c;
    s->off = off;
    s->size = max_bytes;
    s->finished = 0;
    *write_ptr = c->base + off;
    *slot = s;
    return CGPS_OK;
}

int cgps_xmem_finish(cgps_xslot *slot, size_t used)
{
    if (!slot || slot->finished)
        return cgps_fail(CGPS_ERR_ARG, "cgps_xmem_finish: no open slot");
    if (used > slot->size)
        return cgps_fail(CGPS_ERR_CODE_SPACE, "wrote %zu bytes into a slot of %zu", used,
                         slot->size);
    pthread_mutex_lock(&lock);
    struct chunk *c = slot->chunk;
    /* Give back the unused tail if nothing was reserved after it. */
    if (c->bump == slot->off + slot->size)
        c->bump = slot->off + used;
    slot->size = used;
    slot->finished = 1;
    if (--c->writers == 0)
        pthread_cond_broadcast(&writers_done);
    pthread_mutex_unlock(&lock);
    return CGPS_OK;
}

int cgps_xmem_make_exec(cgps_xslot *slot)
{
    if (!slot || !slot->finished)
        return cgps_fail(CGPS_ERR_ARG, "code that is still being written cannot run");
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

int cgps_xmem_seal(cgps_xslot *slot, size_t used)
{
    int rc = cgps_xmem_finish(slot, used);
    return rc < 0 ? rc : cgps_xmem_make_exec(slot);
}

void cgps_xmem_release(cgps_xslot *slot)
{
    if (!slot)
        return;
    pthread_mutex_lock(&lock);
    struct chunk *c = slot->chunk;
    if (!slot->finished && --c->writers == 0)
        pthread_cond_broadcast(&writers_done);
    chunk_unref(c);
    pthread_mutex_unlock(&lock);
    free(slot);
}
