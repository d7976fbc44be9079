/* forcehil port/stm32g474: hooks of the reset handler, defined by each image. */
#ifndef FH_STM32G474_STARTUP_H
#define FH_STM32G474_STARTUP_H

/* after .data/.bss and the FPU, before main */
void startup_early_init(void);
/* main returned rc */
__attribute__((noreturn)) void startup_exit(int rc);
/* an unexpected exception */
__attribute__((noreturn)) void startup_fault(void);

#endif
