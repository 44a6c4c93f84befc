/* x86_regs.h: the x86-64 general-purpose registers, one definition for both
 * emitters (x64_emit.c, simd_emit.c): hardware numbers, how they split into
 * REX and ModRM bits, and their Intel-syntax names (capstone's spelling). */
#ifndef CGPS_X86_REGS_H
#define CGPS_X86_REGS_H

enum x86_reg {
    RAX = 0, RCX, RDX, RBX, RSP, RBP, RSI, RDI,
    R8, R9, R10, R11, R12, R13, R14, R15
};
#define REX_B(r) (((r) >> 3) & 1)  /* the REX extension bit of a register */
#define LOW3(r) ((r) & 7)          /* its ModRM/SIB field */

static const char *const X86_NAME32[16] = {
    "eax", "ecx", "edx", "ebx", "esp", "ebp", "esi", "edi",
    "r8d", "r9d", "r10d", "r11d", "r12d", "r13d", "r14d", "r15d"};
static const char *const X86_NAME64[16] = {
    "rax", "rcx", "rdx", "rbx", "rsp", "rbp", "rsi", "rdi",
    "r8", "r9", "r10", "r11", "r12", "r13", "r14", "r15"};

#endif
