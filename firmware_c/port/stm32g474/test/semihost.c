/* forcehil port/stm32g474 target tests: the start-up hooks under QEMU with semihosting
 * (printf to the host's stdout, the exit code to QEMU's). */
#include <stdio.h>
#include <stdlib.h>

#include "startup.h"

extern void initialise_monitor_handles(void);

void startup_early_init(void)
{
    initialise_monitor_handles();
}

void startup_exit(int rc)
{
    fflush(stdout);
    exit(rc);
}

void startup_fault(void)
{
    printf("FAIL: unexpected exception (HardFault or other)\n");
    fflush(stdout);
    exit(99);
}

/* The tests' heap (test_boot's images, the C library's FILE buffers and strtod): a fixed
 * arena, so that sbrk does not depend on where the start-up code put the stack. */
#include <errno.h>
#include <stddef.h>
#include <stdint.h>

static uint8_t g_heap[512u * 1024u] __attribute__((aligned(8)));
static size_t g_heap_used;

void *_sbrk(ptrdiff_t incr);
void *_sbrk(ptrdiff_t incr)
{
    if (incr < 0 || (size_t)incr > sizeof g_heap - g_heap_used) {
        errno = ENOMEM;
        return (void *)-1;
    }
    void *p = &g_heap[g_heap_used];
    g_heap_used += (size_t)incr;
    return p;
}
