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
