/*
 * forcehil port/stm32g474: the registers this port touches, written for this project
 * from RM0440 (STM32G4 reference manual) and the Cortex-M4 generic user guide. Only
 * what is used is defined; names follow the manual so a reader can look them up.
 */
#ifndef FH_STM32G474_REGS_H
#define FH_STM32G474_REGS_H

#include <stdint.h>

#define REG32(addr) (*(volatile uint32_t *)(uintptr_t)(addr))

/* Cortex-M4 system control space */
#define SCB_VTOR REG32(0xE000ED08u)
#define SCB_AIRCR REG32(0xE000ED0Cu)
#define SCB_AIRCR_SYSRESETREQ (0x05FAu << 16 | 1u << 2)
#define SCB_CPACR REG32(0xE000ED88u)
#define SCB_CPACR_CP10_CP11_FULL (0xFu << 20)
#define SCB_SHPR3 REG32(0xE000ED20u)
#define NVIC_ISER(n) REG32(0xE000E100u + 4u * (n))
#define NVIC_ICPR(n) REG32(0xE000E280u + 4u * (n))
#define NVIC_IPR_BYTE(irq) (*(volatile uint8_t *)(uintptr_t)(0xE000E400u + (irq)))
#define SYSTICK_CSR REG32(0xE000E010u)
#define DEMCR REG32(0xE000EDFCu)
#define DEMCR_TRCENA (1u << 24)
#define DWT_CTRL REG32(0xE0001000u)
#define DWT_CTRL_CYCCNTENA 1u
#define DWT_CYCCNT REG32(0xE0001004u)
#define DWT_LAR REG32(0xE0001FB0u)
#define DWT_LAR_KEY 0xC5ACCE55u

/* RCC (RM0440 section 7.4) */
#define RCC_BASE 0x40021000u
#define RCC_CR REG32(RCC_BASE + 0x00u)
#define RCC_CR_HSION (1u << 8)
#define RCC_CR_HSIRDY (1u << 10)
#define RCC_CR_PLLON (1u << 24)
#define RCC_CR_PLLRDY (1u << 25)
#define RCC_CFGR REG32(RCC_BASE + 0x08u)
#define RCC_CFGR_SW_PLL 3u
#define RCC_CFGR_SWS_MASK (3u << 2)
#define RCC_CFGR_SWS_PLL (3u << 2)
#define RCC_CFGR_HPRE_MASK (0xFu << 4)
#define RCC_CFGR_HPRE_DIV2 (0x8u << 4)
#define RCC_PLLCFGR REG32(RCC_BASE + 0x0Cu)
#define RCC_PLLCFGR_SRC_HSI16 2u
#define RCC_PLLCFGR_M(m) (((m) - 1u) << 4)
#define RCC_PLLCFGR_N(n) ((n) << 8)
#define RCC_PLLCFGR_REN (1u << 24)
#define RCC_PLLCFGR_R_DIV2 (0u << 25)
#define RCC_AHB1ENR REG32(RCC_BASE + 0x48u)
#define RCC_AHB1ENR_FLASHEN (1u << 8)
#define RCC_AHB2ENR REG32(RCC_BASE + 0x4Cu)
#define RCC_AHB2ENR_GPIOAEN (1u << 0)
#define RCC_AHB2ENR_RNGEN (1u << 26)
#define RCC_APB1ENR1 REG32(RCC_BASE + 0x58u)
#define RCC_APB1ENR1_TIM6EN (1u << 4)
#define RCC_APB1ENR1_FDCANEN (1u << 25)
#define RCC_APB1ENR1_PWREN (1u << 28)
#define RCC_CCIPR REG32(RCC_BASE + 0x88u)
#define RCC_CCIPR_FDCANSEL_MASK (3u << 24)
#define RCC_CCIPR_FDCANSEL_PCLK1 (2u << 24)
#define RCC_CCIPR_CLK48SEL_MASK (3u << 26)   /* 00: HSI48 */
#define RCC_CRRCR REG32(RCC_BASE + 0x98u)
#define RCC_CRRCR_HSI48ON (1u << 0)
#define RCC_CRRCR_HSI48RDY (1u << 1)

/* PWR: range 1 boost mode for 170 MHz (RM0440 section 6.1.5) */
#define PWR_CR5 REG32(0x40007080u)
#define PWR_CR5_R1MODE (1u << 8)

/* Embedded flash (RM0440 section 5.7) */
#define FLASH_BASE_REGS 0x40022000u
#define FLASH_ACR REG32(FLASH_BASE_REGS + 0x00u)
#define FLASH_ACR_LATENCY_MASK 0xFu
#define FLASH_ACR_PRFTEN (1u << 8)
#define FLASH_ACR_ICEN (1u << 9)
#define FLASH_ACR_DCEN (1u << 10)
#define FLASH_KEYR REG32(FLASH_BASE_REGS + 0x08u)
#define FLASH_KEY1 0x45670123u
#define FLASH_KEY2 0xCDEF89ABu
#define FLASH_SR REG32(FLASH_BASE_REGS + 0x10u)
#define FLASH_SR_EOP (1u << 0)
#define FLASH_SR_ERRORS 0xC3FAu   /* OPERR PROGERR WRPERR PGAERR SIZERR PGSERR MISERR FASTERR RDERR OPTVERR */
#define FLASH_SR_BSY (1u << 16)
#define FLASH_CR REG32(FLASH_BASE_REGS + 0x14u)
#define FLASH_CR_PG (1u << 0)
#define FLASH_CR_PER (1u << 1)
#define FLASH_CR_PNB_SHIFT 3u
#define FLASH_CR_PNB_MASK (0x7Fu << 3)
#define FLASH_CR_STRT (1u << 16)
#define FLASH_CR_LOCK (1u << 31)

/* GPIO (RM0440 section 9.4) */
#define GPIOA_BASE 0x48000000u
#define GPIO_MODER(b) REG32((b) + 0x00u)
#define GPIO_OSPEEDR(b) REG32((b) + 0x08u)
#define GPIO_AFRH(b) REG32((b) + 0x24u)
#define GPIO_MODE_AF 2u
#define GPIO_AF9_FDCAN1 9u

/* Basic timer TIM6 (RM0440 section 30) */
#define TIM6_BASE 0x40001000u
#define TIM6_CR1 REG32(TIM6_BASE + 0x00u)
#define TIM_CR1_CEN (1u << 0)
#define TIM_CR1_URS (1u << 2)
#define TIM6_DIER REG32(TIM6_BASE + 0x0Cu)
#define TIM_DIER_UIE (1u << 0)
#define TIM6_SR REG32(TIM6_BASE + 0x10u)
#define TIM_SR_UIF (1u << 0)
#define TIM6_EGR REG32(TIM6_BASE + 0x14u)
#define TIM6_PSC REG32(TIM6_BASE + 0x28u)
#define TIM6_ARR REG32(TIM6_BASE + 0x2Cu)

/* RNG (RM0440 section 26) */
#define RNG_BASE 0x50060800u
#define RNG_CR REG32(RNG_BASE + 0x00u)
#define RNG_CR_RNGEN (1u << 2)
#define RNG_SR REG32(RNG_BASE + 0x04u)
#define RNG_SR_DRDY (1u << 0)
#define RNG_SR_CECS (1u << 1)
#define RNG_SR_SECS (1u << 2)
#define RNG_DR REG32(RNG_BASE + 0x08u)

/* FDCAN1 (RM0440 section 44), classic CAN use only */
#define FDCAN1_BASE 0x40006400u
#define FDCAN_REG(off) REG32(FDCAN1_BASE + (off))
#define FDCAN_CCCR FDCAN_REG(0x18u)
#define FDCAN_CCCR_INIT (1u << 0)
#define FDCAN_CCCR_CCE (1u << 1)
#define FDCAN_NBTP FDCAN_REG(0x1Cu)
#define FDCAN_NBTP_VAL(sjw, brp, seg1, seg2) \
    ((((sjw) - 1u) << 25) | (((brp) - 1u) << 16) | (((seg1) - 1u) << 8) | ((seg2) - 1u))
#define FDCAN_PSR FDCAN_REG(0x44u)
#define FDCAN_PSR_BO (1u << 7)
#define FDCAN_IR FDCAN_REG(0x50u)
#define FDCAN_IR_RF0N (1u << 0)
#define FDCAN_IR_RF1N (1u << 3)
#define FDCAN_IE FDCAN_REG(0x54u)
#define FDCAN_ILS FDCAN_REG(0x58u)
#define FDCAN_ILS_RXFIFO1 (1u << 1)   /* FIFO 1 group on interrupt line 1 */
#define FDCAN_ILE FDCAN_REG(0x5Cu)
#define FDCAN_ILE_EINT0 (1u << 0)
#define FDCAN_ILE_EINT1 (1u << 1)
#define FDCAN_RXGFC FDCAN_REG(0x80u)
#define FDCAN_RXGFC_RRFS (1u << 1)    /* reject remote standard frames */
#define FDCAN_RXGFC_RRFE (1u << 0)
#define FDCAN_RXGFC_ANFS_REJECT (2u << 4)
#define FDCAN_RXGFC_ANFE_REJECT (2u << 2)
#define FDCAN_RXGFC_LSS(n) ((uint32_t)(n) << 16)
#define FDCAN_RXFS(fifo) FDCAN_REG(0x90u + 8u * (fifo))
#define FDCAN_RXFS_FL_MASK 0xFu
#define FDCAN_RXFS_GI_SHIFT 8u
#define FDCAN_RXFA(fifo) FDCAN_REG(0x94u + 8u * (fifo))
#define FDCAN_TXBC FDCAN_REG(0xC0u)
#define FDCAN_TXFQS FDCAN_REG(0xC4u)
#define FDCAN_TXFQS_TFQPI_SHIFT 16u
#define FDCAN_TXFQS_TFQF (1u << 21)
#define FDCAN_TXBAR FDCAN_REG(0xCCu)

/* FDCAN1 message RAM: fixed layout on the G4 (RM0440 section 44.3.3) */
#define SRAMCAN_BASE 0x4000A400u
#define SRAMCAN_FLS(i) REG32(SRAMCAN_BASE + 0x000u + 4u * (i))    /* 28 standard filters */
#define SRAMCAN_RXF(fifo, i, w) \
    REG32(SRAMCAN_BASE + ((fifo) ? 0x188u : 0x0B0u) + 72u * (i) + 4u * (w))
#define SRAMCAN_TXB(i, w) REG32(SRAMCAN_BASE + 0x278u + 72u * (i) + 4u * (w))
#define SRAMCAN_WORDS 212u                                         /* 0x350 bytes */
#define FDCAN_SFT_CLASSIC (2u << 30)
#define FDCAN_SFEC_FIFO(fifo) ((1u + (fifo)) << 27)
#define FDCAN_ELEM_XTD (1u << 30)
#define FDCAN_ELEM_RTR (1u << 29)
#define FDCAN_ELEM_STD_ID(id) ((uint32_t)(id) << 18)
#define FDCAN_ELEM_DLC_SHIFT 16u

/* IRQ numbers (RM0440 table 97) */
#define IRQ_FDCAN1_IT0 21u
#define IRQ_FDCAN1_IT1 22u
#define IRQ_TIM6_DAC 54u
#define IRQ_COUNT 102u

#endif
