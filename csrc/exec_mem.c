/* exec_mem.c: PLACEHOLDER until the JIT work lands (refuses everything). */
#include "internal.h"
int cgps_exec_available(void) { return 0; }
int cgps_xmem_reserve(size_t max_bytes, uint8_t **write_ptr, cgps_xslot **slot)
{
    (void)max_bytes; (void)write_ptr; (void)slot;
    return cgps_fail(CGPS_ERR_UNSUPPORTED, "executable memory not implemented yet");
}
int cgps_xmem_seal(cgps_xslot *slot, size_t used) { (void)slot; (void)used; return CGPS_ERR_UNSUPPORTED; }
void cgps_xmem_release(cgps_xslot *slot) { (void)slot; }
