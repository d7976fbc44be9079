/*
 * forcehil proto: ISO-TP (ISO 15765-2) for classic CAN, one link (one request and one
 * response identifier), written for raw frames so that it runs on a microcontroller.
 * The caller owns the buffers, feeds received frames (isotp_on_frame) and polls with
 * the time (isotp_poll) to send pending consecutive frames and run the timeouts.
 * Frames sent are always 8 bytes, padded with the configured byte.
 */
#ifndef FH_ISOTP_H
#define FH_ISOTP_H

#include <stdbool.h>
#include <stdint.h>

#include "fh_can_frame.h"
#include "hal.h"
#include "uds_ids.h"   /* ISOTP_FF12_MAX, the classic 12-bit FF length (protocols/uds.toml) */

/* Above ISOTP_FF12_MAX a FF carries its length in 32 bits (ISO 15765-2:2016 9.6.3.1,
 * the escape sequence); this stack takes up to what its 16-bit buffer lengths hold. */
#define ISOTP_MAX_LEN 65535u
#define ISOTP_N_BS_NS 1000000000ull   /* wait for a flow control */
#define ISOTP_N_CR_NS 1000000000ull   /* wait for the next consecutive frame */
#define ISOTP_MAX_WFT 16u             /* FC WAIT frames accepted in a row */

struct isotp_config {
    uint32_t rx_id, tx_id;   /* 11-bit */
    uint8_t padding;         /* e.g. 0xCC */
    uint8_t block_size;      /* our FC: 0 = no further FC */
    uint8_t st_min;          /* our FC: raw STmin (0..0x7F ms, 0xF1..0xF9 100..900 us) */
};

enum isotp_rx_state { ISOTP_RX_IDLE, ISOTP_RX_BUSY, ISOTP_RX_DONE };
enum isotp_tx_state { ISOTP_TX_IDLE, ISOTP_TX_WAIT_FC, ISOTP_TX_SENDING };

struct isotp_counters {
    uint32_t rx_done, tx_done;
    uint32_t rx_timeouts, tx_timeouts, rx_aborted, tx_aborted, ignored;
};

struct isotp_link {
    struct isotp_config cfg;
    struct hal_can can;
    uint8_t *rx_buf;
    uint16_t rx_cap, rx_len, rx_got;
    uint8_t rx_sn;
    uint8_t rx_bs_left;
    enum isotp_rx_state rx_state;
    uint64_t rx_deadline_ns;
    uint8_t *tx_buf;
    uint16_t tx_cap, tx_len, tx_sent;
    uint8_t tx_sn;
    uint8_t tx_bs, tx_bs_left, tx_wft;
    uint64_t tx_st_min_ns, tx_next_ns, tx_deadline_ns;
    enum isotp_tx_state tx_state;
    struct isotp_counters counters;
};

/**
 * @retval 0 ready
 * @retval FH_ERR_INVAL NULL argument, zero-capacity buffer, or CAN without send
 */
int isotp_init(struct isotp_link *l, const struct isotp_config *cfg, const struct hal_can *can,
               uint8_t *rx_buf, uint16_t rx_cap, uint8_t *tx_buf, uint16_t tx_cap);

/**
 * Feed one received frame (frames of other identifiers are ignored).
 * @retval 0 handled or ignored
 * @retval FH_ERR_INVAL NULL argument
 * @retval other the HAL's error sending our flow control
 */
int isotp_on_frame(struct isotp_link *l, const struct fh_can_frame *f, uint64_t now_ns);

/**
 * Send pending consecutive frames whose STmin has passed; run N_Bs / N_Cr timeouts.
 * @retval 0 done
 * @retval other the HAL's send error (the transfer is aborted)
 */
int isotp_poll(struct isotp_link *l, uint64_t now_ns);

/**
 * Start sending a message (copied). A transfer in progress is replaced.
 * @retval 0 started (a single frame is already on the wire)
 * @retval FH_ERR_INVAL NULL data, len 0
 * @retval FH_ERR_RANGE len above the tx buffer or ISOTP_MAX_LEN
 * @retval other the HAL's send error
 */
int isotp_send(struct isotp_link *l, const uint8_t *data, uint16_t len, uint64_t now_ns);

/** A complete received message, or NULL. It stays valid until isotp_rx_release(). */
const uint8_t *isotp_rx_message(const struct isotp_link *l, uint16_t *len);
void isotp_rx_release(struct isotp_link *l);

bool isotp_tx_busy(const struct isotp_link *l);

/** STmin raw byte to ns (reserved values mean 127 ms, as ISO 15765-2 asks). */
uint64_t isotp_st_min_ns(uint8_t raw);

#endif
