/*
 * forcehil port/stm32g474: vector table and reset handler (bootloader, application and
 * the target tests under QEMU). No C library start-up: .data is copied and .bss zeroed
 * here, the FPU is enabled before any float code runs, and main's return value goes to
 * startup_exit(), which the images define as a reset and the tests as a semihosting exit.
 */
#include <stdint.h>

#include "regs.h"
#include "startup.h"

/* linker symbols: addresses only, compared as integers (they are different objects to C) */
extern uint32_t _sidata[], _sdata[], _edata[], _sbss[], _ebss[], _estack[];
extern const uint32_t g_vectors[];
int main(void);

void Reset_Handler(void);
void Default_Handler(void);

void Reset_Handler(void)
{
    SCB_VTOR = (uint32_t)(uintptr_t)g_vectors;   /* an application runs from a slot */
    SCB_CPACR |= SCB_CPACR_CP10_CP11_FULL;
    __asm volatile("dsb\n\tisb" ::: "memory");
    const uintptr_t n_data = ((uintptr_t)_edata - (uintptr_t)_sdata) / 4u;
    for (uintptr_t i = 0; i < n_data; i++) {
        _sdata[i] = _sidata[i];
    }
    const uintptr_t n_bss = ((uintptr_t)_ebss - (uintptr_t)_sbss) / 4u;
    for (uintptr_t i = 0; i < n_bss; i++) {
        _sbss[i] = 0u;
    }
    startup_early_init();
    startup_exit(main());
}

void Default_Handler(void)
{
    startup_fault();
}

#define WEAK_ALIAS __attribute__((weak, alias("Default_Handler")))
void NMI_Handler(void) WEAK_ALIAS;
void HardFault_Handler(void) WEAK_ALIAS;
void MemManage_Handler(void) WEAK_ALIAS;
void BusFault_Handler(void) WEAK_ALIAS;
void UsageFault_Handler(void) WEAK_ALIAS;
void SVC_Handler(void) WEAK_ALIAS;
void PendSV_Handler(void) WEAK_ALIAS;
void SysTick_Handler(void) WEAK_ALIAS;
void FDCAN1_IT0_IRQHandler(void) WEAK_ALIAS;
void FDCAN1_IT1_IRQHandler(void) WEAK_ALIAS;
void TIM6_DAC_IRQHandler(void) WEAK_ALIAS;

typedef void (*vector_fn)(void);

__attribute__((section(".isr_vector"), used))
const uint32_t g_vectors[16u + IRQ_COUNT] = {
    [0] = (uint32_t)(uintptr_t)_estack,
    [1] = (uint32_t)(uintptr_t)Reset_Handler,
    [2] = (uint32_t)(uintptr_t)NMI_Handler,
    [3] = (uint32_t)(uintptr_t)HardFault_Handler,
    [4] = (uint32_t)(uintptr_t)MemManage_Handler,
    [5] = (uint32_t)(uintptr_t)BusFault_Handler,
    [6] = (uint32_t)(uintptr_t)UsageFault_Handler,
    [11] = (uint32_t)(uintptr_t)SVC_Handler,
    [14] = (uint32_t)(uintptr_t)PendSV_Handler,
    [15] = (uint32_t)(uintptr_t)SysTick_Handler,
    [16u + IRQ_FDCAN1_IT0] = (uint32_t)(uintptr_t)FDCAN1_IT0_IRQHandler,
    [16u + IRQ_FDCAN1_IT1] = (uint32_t)(uintptr_t)FDCAN1_IT1_IRQHandler,
    [16u + IRQ_TIM6_DAC] = (uint32_t)(uintptr_t)TIM6_DAC_IRQHandler,
};
