/* forcehil port/stm32g474: drivers (see hw.h). Register names as in RM0440. */
#include "hw.h"

#include <string.h>

#include "board.h"
#include "regs.h"

#define PRIO_BITS 4u   /* the G4 implements the top 4 bits of each priority byte */

static void nvic_enable(uint32_t irq, uint8_t priority)
{
    NVIC_IPR_BYTE(irq) = (uint8_t)(priority << (8u - PRIO_BITS));
    NVIC_ICPR(irq / 32u) = 1u << (irq % 32u);
    NVIC_ISER(irq / 32u) = 1u << (irq % 32u);
}

static uint32_t irq_save(void)
{
    uint32_t primask;
    __asm volatile("mrs %0, primask\n\tcpsid i" : "=r"(primask)::"memory");
    return primask;
}

static void irq_restore(uint32_t primask)
{
    __asm volatile("msr primask, %0" ::"r"(primask) : "memory");
}

/* ---- clocks ---------------------------------------------------------------------- */

void hw_clock_init(void)
{
    /* Above 150 MHz: range 1 boost mode, 4 wait states, AHB /2 while switching
     * (RM0440 section 7.2.7: no step of more than 80 MHz on HCLK at once). */
    RCC_APB1ENR1 |= RCC_APB1ENR1_PWREN;
    RCC_AHB1ENR |= RCC_AHB1ENR_FLASHEN;
    PWR_CR5 &= ~PWR_CR5_R1MODE;
    FLASH_ACR = (FLASH_ACR & ~FLASH_ACR_LATENCY_MASK) | 4u | FLASH_ACR_PRFTEN |
                FLASH_ACR_ICEN | FLASH_ACR_DCEN;
    while ((FLASH_ACR & FLASH_ACR_LATENCY_MASK) != 4u) {
    }
    RCC_CR |= RCC_CR_HSION;
    while ((RCC_CR & RCC_CR_HSIRDY) == 0u) {
    }
    /* 16 MHz / M 4 x N 85 / R 2 = 170 MHz */
    RCC_PLLCFGR = RCC_PLLCFGR_SRC_HSI16 | RCC_PLLCFGR_M(4u) | RCC_PLLCFGR_N(85u) |
                  RCC_PLLCFGR_R_DIV2 | RCC_PLLCFGR_REN;
    RCC_CR |= RCC_CR_PLLON;
    while ((RCC_CR & RCC_CR_PLLRDY) == 0u) {
    }
    RCC_CFGR = (RCC_CFGR & ~RCC_CFGR_HPRE_MASK) | RCC_CFGR_HPRE_DIV2;
    RCC_CFGR = (RCC_CFGR & ~3u) | RCC_CFGR_SW_PLL;
    while ((RCC_CFGR & RCC_CFGR_SWS_MASK) != RCC_CFGR_SWS_PLL) {
    }
    for (volatile uint32_t i = 0; i < 200u; i++) {   /* >= 1 us at 85 MHz */
    }
    RCC_CFGR &= ~RCC_CFGR_HPRE_MASK;
    RCC_CRRCR |= RCC_CRRCR_HSI48ON;   /* the RNG's clock */
    while ((RCC_CRRCR & RCC_CRRCR_HSI48RDY) == 0u) {
    }
    RCC_CCIPR &= ~RCC_CCIPR_CLK48SEL_MASK;
    DEMCR |= DEMCR_TRCENA;
    DWT_LAR = DWT_LAR_KEY;
    DWT_CYCCNT = 0u;
    DWT_CTRL |= DWT_CTRL_CYCCNTENA;
}

uint32_t hw_cycles(void)
{
    return DWT_CYCCNT;
}

static uint64_t clock_now_ns(void *ctx)
{
    struct hw_clock *c = ctx;
    const uint32_t saved = irq_save();
    const uint32_t now = DWT_CYCCNT;
    if (now < c->last) {
        c->high += 1ull << 32;
    }
    c->last = now;
    const uint64_t cycles = c->high | now;
    irq_restore(saved);
    /* ns = cycles * 1e9 / 170e6 = cycles * 100 / 17, exact in 64 bits for 3,400 years */
    return cycles * 100u / 17u;
}

static const struct hal_clock_ops clock_ops = { .now_ns = clock_now_ns };

void hw_clock_hal(struct hw_clock *c, struct hal_clock *hal)
{
    c->last = DWT_CYCCNT;
    c->high = 0u;
    hal->ops = &clock_ops;
    hal->ctx = c;
}

/* ---- tick timer -------------------------------------------------------------------- */

int hw_tick_timer_start(uint32_t period_us, uint8_t nvic_priority)
{
    if (period_us == 0u || period_us > 65535u) {
        return FH_ERR_RANGE;
    }
    RCC_APB1ENR1 |= RCC_APB1ENR1_TIM6EN;
    TIM6_CR1 = 0u;
    TIM6_PSC = BOARD_SYSCLK_HZ / 1000000u - 1u;   /* 1 MHz: APB1 = SYSCLK, no prescaler */
    TIM6_ARR = period_us - 1u;
    TIM6_CR1 = TIM_CR1_URS;
    TIM6_EGR = 1u;            /* load PSC now; URS keeps this from raising UIF */
    TIM6_SR = 0u;
    TIM6_DIER = TIM_DIER_UIE;
    nvic_enable(IRQ_TIM6_DAC, nvic_priority);
    TIM6_CR1 |= TIM_CR1_CEN;
    return FH_OK;
}

/* ---- FDCAN1 ------------------------------------------------------------------------ */

static int can_send(void *ctx, const struct fh_can_frame *f)
{
    struct hw_can *c = ctx;
    const uint32_t saved = irq_save();
    const uint32_t fqs = FDCAN_TXFQS;
    if ((fqs & FDCAN_TXFQS_TFQF) != 0u) {
        c->tx_full++;
        irq_restore(saved);
        return FH_ERR_FULL;
    }
    const uint32_t i = (fqs >> FDCAN_TXFQS_TFQPI_SHIFT) & 3u;
    uint32_t w[2] = { 0u, 0u };
    memcpy(w, f->data, f->dlc);
    SRAMCAN_TXB(i, 0) = FDCAN_ELEM_STD_ID(f->id & 0x7FFu);
    SRAMCAN_TXB(i, 1) = (uint32_t)f->dlc << FDCAN_ELEM_DLC_SHIFT;
    SRAMCAN_TXB(i, 2) = w[0];
    SRAMCAN_TXB(i, 3) = w[1];
    FDCAN_TXBAR = 1u << i;
    irq_restore(saved);
    return FH_OK;
}

int hw_can_take(uint32_t fifo, struct fh_can_frame *f)
{
    const uint32_t s = FDCAN_RXFS(fifo);
    if ((s & FDCAN_RXFS_FL_MASK) == 0u) {
        return FH_ERR_TIMEOUT;
    }
    const uint32_t i = (s >> FDCAN_RXFS_GI_SHIFT) & 3u;
    const uint32_t r0 = SRAMCAN_RXF(fifo, i, 0);
    const uint32_t r1 = SRAMCAN_RXF(fifo, i, 1);
    const uint32_t w[2] = { SRAMCAN_RXF(fifo, i, 2), SRAMCAN_RXF(fifo, i, 3) };
    FDCAN_RXFA(fifo) = i;
    f->id = (r0 >> 18) & 0x7FFu;   /* the filters take standard data frames only */
    uint8_t dlc = (uint8_t)((r1 >> FDCAN_ELEM_DLC_SHIFT) & 0xFu);
    f->dlc = dlc > FH_CAN_MAX_DLC ? FH_CAN_MAX_DLC : dlc;
    memcpy(f->data, w, sizeof f->data);
    return FH_OK;
}

void hw_can_irq_ack(uint32_t fifo)
{
    FDCAN_IR = fifo == 0u ? FDCAN_IR_RF0N : FDCAN_IR_RF1N;
}

/* polling receive for the HAL (the images use the interrupts and hw_can_take) */
static int can_recv(void *ctx, struct fh_can_frame *f, uint32_t timeout_us)
{
    (void)ctx;
    const uint32_t start = DWT_CYCCNT;
    const uint32_t limit = timeout_us * (BOARD_SYSCLK_HZ / 1000000u);
    do {
        if (hw_can_take(HW_CAN_FIFO_SENSOR, f) == FH_OK ||
            hw_can_take(HW_CAN_FIFO_OTHER, f) == FH_OK) {
            return FH_OK;
        }
    } while (DWT_CYCCNT - start < limit);
    return FH_ERR_TIMEOUT;
}

static const struct hal_can_ops can_ops = { .send = can_send, .recv = can_recv };

int hw_can_init(struct hw_can *c, struct hal_can *hal, uint32_t sensor_id,
                const uint32_t *other_ids, uint32_t n_other, uint8_t nvic_priority)
{
    if (n_other > HW_CAN_OTHER_IDS_MAX || sensor_id > 0x7FFu) {
        return FH_ERR_RANGE;
    }
    /* 170 MHz / (10 x 17 tq) = 1 Mbit/s, sample point at 14/17 = 82 % */
    _Static_assert(BOARD_SYSCLK_HZ % (17u * BOARD_CAN_BITRATE) == 0u, "CAN bit timing");
    const uint32_t brp = BOARD_SYSCLK_HZ / (17u * BOARD_CAN_BITRATE);
    c->tx_full = 0u;
    RCC_CCIPR = (RCC_CCIPR & ~RCC_CCIPR_FDCANSEL_MASK) | RCC_CCIPR_FDCANSEL_PCLK1;
    RCC_APB1ENR1 |= RCC_APB1ENR1_FDCANEN;
    RCC_AHB2ENR |= RCC_AHB2ENR_GPIOAEN;
    /* PA11, PA12: alternate function 9 */
    GPIO_MODER(GPIOA_BASE) = (GPIO_MODER(GPIOA_BASE) & ~(0xFu << 22)) |
                             (GPIO_MODE_AF << 22) | (GPIO_MODE_AF << 24);
    GPIO_OSPEEDR(GPIOA_BASE) |= 0xFu << 22;
    GPIO_AFRH(GPIOA_BASE) = (GPIO_AFRH(GPIOA_BASE) & ~(0xFFu << 12)) |
                            (GPIO_AF9_FDCAN1 << 12) | (GPIO_AF9_FDCAN1 << 16);

    FDCAN_CCCR |= FDCAN_CCCR_INIT;
    while ((FDCAN_CCCR & FDCAN_CCCR_INIT) == 0u) {
    }
    FDCAN_CCCR |= FDCAN_CCCR_CCE;   /* classic CAN: FDOE and BRSE stay 0 */
    for (uint32_t i = 0; i < SRAMCAN_WORDS; i++) {
        REG32(SRAMCAN_BASE + 4u * i) = 0u;
    }
    FDCAN_NBTP = FDCAN_NBTP_VAL(3u, brp, 13u, 3u);
    SRAMCAN_FLS(0) = FDCAN_SFT_CLASSIC | FDCAN_SFEC_FIFO(HW_CAN_FIFO_SENSOR) |
                     (sensor_id << 16) | 0x7FFu;
    for (uint32_t i = 0; i < n_other; i++) {
        SRAMCAN_FLS(1u + i) = FDCAN_SFT_CLASSIC | FDCAN_SFEC_FIFO(HW_CAN_FIFO_OTHER) |
                              ((other_ids[i] & 0x7FFu) << 16) | 0x7FFu;
    }
    FDCAN_RXGFC = FDCAN_RXGFC_LSS(1u + n_other) | FDCAN_RXGFC_ANFS_REJECT |
                  FDCAN_RXGFC_ANFE_REJECT | FDCAN_RXGFC_RRFS | FDCAN_RXGFC_RRFE;
    FDCAN_TXBC = 0u;   /* TX FIFO mode: frames leave in the order queued */
    FDCAN_IE = FDCAN_IR_RF0N | FDCAN_IR_RF1N;
    FDCAN_ILS = FDCAN_ILS_RXFIFO1;
    FDCAN_ILE = FDCAN_ILE_EINT0 | FDCAN_ILE_EINT1;
    FDCAN_CCCR &= ~FDCAN_CCCR_INIT;
    while ((FDCAN_CCCR & FDCAN_CCCR_INIT) != 0u) {
    }
    if (nvic_priority != HW_NO_IRQ) {
        nvic_enable(IRQ_FDCAN1_IT0, nvic_priority);
        nvic_enable(IRQ_FDCAN1_IT1, nvic_priority);
    }
    hal->ops = &can_ops;
    hal->ctx = c;
    return FH_OK;
}

/* ---- flash ------------------------------------------------------------------------- */

static void flash_unlock(void)
{
    if ((FLASH_CR & FLASH_CR_LOCK) != 0u) {
        FLASH_KEYR = FLASH_KEY1;
        FLASH_KEYR = FLASH_KEY2;
    }
}

/* wait for the operation, clear its flags; 0 or FH_ERR_IO */
static int flash_wait(struct hw_flash *f)
{
    while ((FLASH_SR & FLASH_SR_BSY) != 0u) {
    }
    const uint32_t sr = FLASH_SR;
    FLASH_SR = sr & (FLASH_SR_ERRORS | FLASH_SR_EOP);   /* write 1 to clear */
    if ((sr & FLASH_SR_ERRORS) != 0u) {
        f->errors++;
        return FH_ERR_IO;
    }
    return FH_OK;
}

static bool in_writable(uint32_t offset, uint32_t len)
{
    return offset >= BOARD_META_OFFSET && offset <= BOARD_FLASH_SIZE &&
           len <= BOARD_FLASH_SIZE - offset;
}

static int flash_erase(void *ctx, uint32_t offset, uint32_t len)
{
    struct hw_flash *f = ctx;
    if (!in_writable(offset, len) || offset % BOARD_PAGE_SIZE != 0u ||
        len % BOARD_PAGE_SIZE != 0u) {
        return FH_ERR_RANGE;
    }
    int rc = FH_OK;
    flash_unlock();
    for (uint32_t page = offset / BOARD_PAGE_SIZE; rc == FH_OK &&
         page < (offset + len) / BOARD_PAGE_SIZE; page++) {
        (void)flash_wait(f);
        FLASH_CR = FLASH_CR_PER | (page << FLASH_CR_PNB_SHIFT);
        FLASH_CR |= FLASH_CR_STRT;
        rc = flash_wait(f);
        FLASH_CR = 0u;
    }
    FLASH_CR = FLASH_CR_LOCK;
    return rc;
}

static int flash_write(void *ctx, uint32_t offset, const void *data, uint32_t len)
{
    struct hw_flash *f = ctx;
    if (!in_writable(offset, len) || offset % BOARD_WORD_SIZE != 0u ||
        len % BOARD_WORD_SIZE != 0u) {
        return FH_ERR_RANGE;
    }
    const uint8_t *src = data;
    int rc = FH_OK;
    flash_unlock();
    (void)flash_wait(f);
    FLASH_CR = FLASH_CR_PG;
    for (uint32_t done = 0; rc == FH_OK && done < len; done += BOARD_WORD_SIZE) {
        volatile uint32_t *dst = (volatile uint32_t *)(uintptr_t)(BOARD_FLASH_BASE + offset + done);
        const uint64_t *erased = (const uint64_t *)(uintptr_t)(BOARD_FLASH_BASE + offset + done);
        if (*erased != UINT64_MAX) {
            rc = FH_ERR_STATE;   /* the part would flag PROGERR: only erased words */
            break;
        }
        uint32_t w[2];
        memcpy(w, src + done, sizeof w);
        dst[0] = w[0];   /* low word then high word: one double-word program */
        dst[1] = w[1];
        rc = flash_wait(f);
    }
    FLASH_CR = FLASH_CR_LOCK;
    return rc;
}

static int flash_read(void *ctx, uint32_t offset, void *data, uint32_t len)
{
    (void)ctx;
    if (offset > BOARD_FLASH_SIZE || len > BOARD_FLASH_SIZE - offset) {
        return FH_ERR_RANGE;
    }
    memcpy(data, (const void *)(uintptr_t)(BOARD_FLASH_BASE + offset), len);
    return FH_OK;
}

static const struct hal_flash_ops flash_ops = {
    .erase = flash_erase, .write = flash_write, .read = flash_read,
};

void hw_flash_hal(struct hw_flash *f, struct hal_flash *hal)
{
    f->errors = 0u;
    hal->ops = &flash_ops;
    hal->ctx = f;
}

/* ---- RNG, reset ------------------------------------------------------------------- */

bool hw_rng_u32(uint32_t *out)
{
    if ((RCC_AHB2ENR & RCC_AHB2ENR_RNGEN) == 0u) {
        RCC_AHB2ENR |= RCC_AHB2ENR_RNGEN;
        RNG_CR |= RNG_CR_RNGEN;
    }
    for (uint32_t tries = 0; tries < 100000u; tries++) {
        const uint32_t sr = RNG_SR;
        if ((sr & (RNG_SR_CECS | RNG_SR_SECS)) != 0u) {
            return false;
        }
        if ((sr & RNG_SR_DRDY) != 0u) {
            *out = RNG_DR;
            return true;
        }
    }
    return false;
}

void hw_reset(void)
{
    __asm volatile("dsb" ::: "memory");
    SCB_AIRCR = SCB_AIRCR_SYSRESETREQ;
    __asm volatile("dsb" ::: "memory");
    for (;;) {
    }
}

static int reset_op(void *ctx)
{
    (void)ctx;
    hw_reset();
}

static const struct hal_reset_ops reset_ops = { .reset = reset_op };

void hw_reset_hal(struct hal_reset *hal)
{
    hal->ops = &reset_ops;
    hal->ctx = NULL;
}
