/* cgps.h: the public interface of cgps's native core.
 *
 * csrc/build_ffi.py reads this file verbatim as the cffi cdef, so it holds
 * only what cdef understands: typedefs, prototypes and integer #defines.
 * No #include, no #if, no macros with arguments.  C sources include
 * "internal.h", which includes <stdint.h> and <stddef.h> before this file.
 *
 * Every function that can fail returns a negative CGPS_ERR_* code and sets a
 * thread-local message (cgps_last_error) and, for CGPS_ERR_OS, errno
 * (cgps_last_errno); cgps/native.py turns those into Python exceptions.
 *
 * The machine (docs/design.md): registers r0..r7 of 32 bits; instruction word:
 * op bits 0-2, rd bits 3-5, rs bits 6-8, immediate flag bit 9, x bits 10-22,
 * bits 23-31 zero.  ADD SUB MUL wrap mod 2^32; shifts use x & 31; SHR is
 * logical.  r0..r(k-1) hold the inputs, the rest start at 0; outputs are
 * r0..r(m-1).
 */

/* ---- limits of the machine ---- */
#define CGPS_MAX_WORDS 256
#define CGPS_NREGS 8

/* ---- error codes ---- */
#define CGPS_OK 0
#define CGPS_ERR_ARG -1          /* a bad argument (shape, count, NULL) */
#define CGPS_ERR_WORD -2         /* an invalid instruction word */
#define CGPS_ERR_NOMEM -3        /* malloc failed */
#define CGPS_ERR_OS -4           /* mmap/mprotect failed: see cgps_last_errno */
#define CGPS_ERR_UNSUPPORTED -5  /* target not available on this CPU or OS */
#define CGPS_ERR_CODE_SPACE -6   /* the code buffer would overflow */
#define CGPS_ERR_WHITELIST -7    /* the emitter refused an instruction */

/* ---- errors (errors.c) ---- */
const char *cgps_last_error(void);
int cgps_last_errno(void);

/* ---- machine targets (cpu.c) ---- */
#define CGPS_TARGET_SCALAR 0     /* scalar x86-64, one case at a time */
#define CGPS_TARGET_AVX2 1       /* ymm, 8 int32 lanes */
#define CGPS_TARGET_AVX512 2     /* zmm, 16 int32 lanes */

/* 1 when code for the target can be generated and run here: the CPU has
 * it (cpuid), the OS saves its state (xgetbv) and executable mappings work. */
int cgps_target_supported(int target);

/* ---- compiled programs (fn.c dispatches to x64_emit.c / simd_emit.c) ----
 *
 * cgps_compile emits machine code for words[0..n_words) (0 <= n_words <=
 * CGPS_MAX_WORDS; an empty program copies inputs to outputs) into
 * executable memory that is never writable and executable at once.
 * cgps_run evaluates it on n_cases cases: x is row-major n_cases x n_inputs,
 * y row-major n_cases x n_outputs.  The loop over cases runs inside the
 * generated code.  cgps_run may be called from several threads at once. */
typedef struct cgps_fn cgps_fn;

int cgps_compile(const uint32_t *words, size_t n_words, int n_inputs,
                 int n_outputs, int target, cgps_fn **out);
/* The same, returning the fn (NULL on failure: cgps_last_code() says why):
 * one argument less to make for each of many compiles. */
cgps_fn *cgps_compile_fn(const uint32_t *words, size_t n_words, int n_inputs,
                         int n_outputs, int target);
int cgps_last_code(void);
void cgps_fn_free(cgps_fn *fn);
int cgps_run(cgps_fn *fn, const int32_t *x, int32_t *y, size_t n_cases);

/* ---- prepared cases and many programs per call (fn.c) ----
 * cgps_cases holds fitness cases converted once: rows (n x k row-major, as
 * for cgps_run) and, for the vector targets, the same cases as column
 * blocks of 8 (AVX2) or 16 (AVX-512) lanes ([block][input][lane]), padded
 * with zero cases to a multiple of CGPS_CASES_PAD (made by
 * cgps_cases_blocks; a NULL blocks pointer: the runner transposes from the
 * rows itself).  The memory is the caller's and must outlive the calls. */
#define CGPS_CASES_PAD 64
typedef struct {
    const int32_t *rows;
    const int32_t *blocks8;
    const int32_t *blocks16;
    size_t n;
    int k;
} cgps_cases;

/* out: round_up(n, CGPS_CASES_PAD) * k int32 values; lanes 8 or 16. */
int cgps_cases_blocks(const int32_t *x, size_t n, int k, int lanes, int32_t *out);
/* y: n x n_outputs row-major, the same values as cgps_run on c->rows. */
int cgps_run_cases(cgps_fn *fn, const cgps_cases *c, int32_t *y);
/* Every program of fns on the same cases: y is n_fns x n x m (each fn has
 * n_outputs m); all fns must share the shape. */
int cgps_batch_run(cgps_fn *const *fns, size_t n_fns, const cgps_cases *c, int32_t *y);
/* err[p] = sum over cases and outputs of |y_p - target| as exact integers
 * (each term < 2^32; refused when n x m >= 2^32, so the uint64 sum never
 * wraps); target is n x m row-major int32.  No output is stored. */
int cgps_batch_error(cgps_fn *const *fns, size_t n_fns, const cgps_cases *c,
                     const int32_t *target, uint64_t *err);

/* The bytes of the generated code, as they are executed. */
const uint8_t *cgps_fn_code(const cgps_fn *fn, size_t *size);
/* The address of the generated code (for the page-protection tests). */
uintptr_t cgps_fn_address(const cgps_fn *fn);
/* Intel-syntax listing, one emitted instruction a line, in the order of the
 * bytes ("offset<TAB>mnemonic operands\n"); NUL-terminated, owned by fn.
 * Built on first request (see cgps_fn_render_listing); "" if that fails. */
const char *cgps_fn_listing(cgps_fn *fn);

/* ---- effective code (analysis.c) ----
 * mask[i] = 1 when instruction i can reach an output r0..r(n_outputs-1)
 * (a backward liveness pass); removing the others changes no output. */
int cgps_effective_mask(const uint32_t *words, size_t n_words, int n_outputs,
                        uint8_t *mask);

/* ---- single-instruction encoder, for the golden-table tests (x64_emit.c) ----
 * Encodes the x86-64 instruction(s) that implement one GP instruction
 * `rd = rs OP x` on hardware registers, exactly as cgps_compile would, into
 * buf; returns the byte count or a negative error.  hw_* are hardware
 * register numbers (rax=0 .. r15=15); with is_imm, x is the immediate,
 * otherwise the hardware number of rt. */
int cgps_x64_encode_gp(int op, int hw_rd, int hw_rs, int is_imm, int x,
                       uint8_t *buf, size_t cap);

/* cgps_fn_render_listing (fn.c): compiles emit no listing (text costs far
 * more than bytes); this emits the program again with the listing on and
 * checks the bytes are the same.  cgps_fn_listing calls it; call it first
 * to get its error.  A no-op once done. */
int cgps_fn_render_listing(cgps_fn *fn);

/* ---- scalar JIT extras (x64_emit.c; added with the scalar JIT) ----
 * cgps_x64_whitelist: the mnemonics the emitter can emit, space-separated,
 * from its encoding table.  cgps_x64_gp_register: the hardware register
 * that holds GP register r<gp> (negative error when gp is not 0..7). */
const char *cgps_x64_whitelist(void);
int cgps_x64_gp_register(int gp);
/* Shifts by a register: mode 1 BMI2 shlx/shrx, 0 mov ecx + shl/shr cl, -1
 * (the default) BMI2 when the CPU has it, 2 only asks.  Applies to later
 * compiles and to cgps_x64_encode_gp; returns the mode in effect (0/1). */
int cgps_x64_set_bmi2(int mode);
/* Benchmark support (fn.c): compile words `count` times (scalar target), in batches
 * of `batch` (1..1024) programs that are sealed ready to run and then freed:
 * the cost of emit + seal without Python in the way. */
int cgps_x64_compile_many(const uint32_t *words, size_t n_words, int n_inputs,
                          int n_outputs, size_t count, size_t batch);

/* ---- the C interpreter (interp.c) ----
 * Applies each instruction to a block of cases at a time, with the vector
 * width chosen at run time from the CPU.  Same arguments and layout as
 * cgps_run. */
int cgps_interp_run(const uint32_t *words, size_t n_words, int n_inputs,
                    int n_outputs, const int32_t *x, int32_t *y,
                    size_t n_cases);
/* The code path the interpreter chose on this CPU: "avx512", "avx2", "sse2"
 * or "generic". */
const char *cgps_interp_variant(void);

/* ---- SIMD back end extras (simd_emit.c; block owned by the simd work) ----
 * cgps_simd_emit_only: emit AVX2 or AVX-512 code for a program into plain
 * (never executable) memory, for inspection: cgps_fn_code and
 * cgps_fn_listing work, cgps_run refuses.  Works whatever the CPU, so the
 * tests can decode AVX-512 code on a machine that cannot run it.
 * cgps_simd_image: the code followed by its constant pool (rip-relative
 * operands point into it), for emulating the code in tests; NULL for a fn
 * of another back end.
 * cgps_simd_whitelist: the mnemonics the emitter may ever emit for a target,
 * space-separated (the emitter refuses any other).
 */
int cgps_simd_emit_only(const uint32_t *words, size_t n_words, int n_inputs,
                        int n_outputs, int target, cgps_fn **out);
const uint8_t *cgps_simd_image(const cgps_fn *fn, size_t *size);
const char *cgps_simd_whitelist(int target);

/* ---- the machine's limit for the GP mix (limit.c) ----
 * cgps_limit runs `iterations` loops of a kernel of 256 GP instructions in
 * the instruction forms of the target's back end (scalar, AVX2, AVX-512),
 * in the mix of a random program (each operator equally often, half of
 * them with an immediate, exactly), arranged so that every latency is
 * hidden: the throughput of the mix.  *seconds is the time, *gp_ops the GP
 * operations (instructions x cases) done. */
int cgps_limit(int target, uint64_t iterations, uint32_t seed, double *seconds,
               uint64_t *gp_ops);
