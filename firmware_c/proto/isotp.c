#include "isotp.h"

#include <string.h>

#define PCI_SF 0x0u
#define PCI_FF 0x1u
#define PCI_CF 0x2u
#define PCI_FC 0x3u
#define FC_CTS 0x0u
#define FC_WAIT 0x1u
#define FC_OVFLW 0x2u
#define SF_MAX 7u
#define FF_HEAD 2u       /* PCI and 12-bit length: 6 data bytes */
#define FF_ESC_HEAD 6u   /* PCI 0x10 0x00 and a 32-bit length (escape): 2 data bytes */
#define CF_DATA 7u

uint64_t isotp_st_min_ns(uint8_t raw)
{
    if (raw <= 0x7Fu) {
        return (uint64_t)raw * 1000000ull;
    }
    if (raw >= 0xF1u && raw <= 0xF9u) {
        return (uint64_t)(raw - 0xF0u) * 100000ull;
    }
    return 127000000ull;
}

int isotp_init(struct isotp_link *l, const struct isotp_config *cfg, const struct hal_can *can,
               uint8_t *rx_buf, uint16_t rx_cap, uint8_t *tx_buf, uint16_t tx_cap)
{
    if (l == NULL || cfg == NULL || can == NULL || can->ops == NULL || can->ops->send == NULL ||
        rx_buf == NULL || tx_buf == NULL || rx_cap == 0u || tx_cap == 0u) {
        return FH_ERR_INVAL;
    }
    memset(l, 0, sizeof *l);
    l->cfg = *cfg;
    l->can = *can;
    l->rx_buf = rx_buf;
    l->rx_cap = rx_cap;   /* a uint16_t: at most ISOTP_MAX_LEN */
    l->tx_buf = tx_buf;
    l->tx_cap = tx_cap;
    return FH_OK;
}

static int send_raw(struct isotp_link *l, const uint8_t *data, uint8_t n)
{
    struct fh_can_frame f = { .id = l->cfg.tx_id, .dlc = FH_CAN_MAX_DLC };
    memset(f.data, l->cfg.padding, sizeof f.data);
    memcpy(f.data, data, n);
    return hal_can_send(&l->can, &f);
}

static int send_fc(struct isotp_link *l, uint8_t status)
{
    const uint8_t fc[3] = { (uint8_t)((PCI_FC << 4) | status), l->cfg.block_size, l->cfg.st_min };
    return send_raw(l, fc, sizeof fc);
}

static void rx_abort(struct isotp_link *l)
{
    l->rx_state = ISOTP_RX_IDLE;
    l->counters.rx_aborted++;
}

static int on_sf(struct isotp_link *l, const struct fh_can_frame *f)
{
    const uint8_t len = f->data[0] & 0x0Fu;
    if (len == 0u || len > SF_MAX || len + 1u > f->dlc || len > l->rx_cap) {
        l->counters.ignored++;
        return FH_OK;
    }
    if (l->rx_state == ISOTP_RX_BUSY) {
        rx_abort(l);   /* a new SF replaces a segmented message in progress */
    }
    memcpy(l->rx_buf, &f->data[1], len);
    l->rx_len = len;
    l->rx_state = ISOTP_RX_DONE;
    l->counters.rx_done++;
    return FH_OK;
}

static int on_ff(struct isotp_link *l, const struct fh_can_frame *f, uint64_t now_ns)
{
    uint32_t len = ((uint32_t)(f->data[0] & 0x0Fu) << 8) | f->data[1];
    uint8_t head = FF_HEAD;
    if (len == 0u) {
        /* the escape sequence; one that a 12-bit FF could carry is ignored as well */
        len = ((uint32_t)f->data[2] << 24) | ((uint32_t)f->data[3] << 16) |
              ((uint32_t)f->data[4] << 8) | f->data[5];
        head = FF_ESC_HEAD;
        if (len <= ISOTP_FF12_MAX) {
            len = 0u;
        }
    }
    if (f->dlc != FH_CAN_MAX_DLC || len <= SF_MAX) {
        l->counters.ignored++;   /* ISO 15765-2: an FF that a SF could carry is ignored */
        return FH_OK;
    }
    if (len > l->rx_cap) {
        l->counters.rx_aborted++;
        return send_fc(l, FC_OVFLW);
    }
    if (l->rx_state == ISOTP_RX_BUSY) {
        rx_abort(l);
    }
    const uint8_t n = (uint8_t)(FH_CAN_MAX_DLC - head);
    memcpy(l->rx_buf, &f->data[head], n);
    l->rx_len = (uint16_t)len;
    l->rx_got = n;
    l->rx_sn = 1u;
    l->rx_bs_left = l->cfg.block_size;
    l->rx_state = ISOTP_RX_BUSY;
    l->rx_deadline_ns = now_ns + ISOTP_N_CR_NS;
    return send_fc(l, FC_CTS);
}

static int on_cf(struct isotp_link *l, const struct fh_can_frame *f, uint64_t now_ns)
{
    if (l->rx_state != ISOTP_RX_BUSY) {
        l->counters.ignored++;
        return FH_OK;
    }
    if ((f->data[0] & 0x0Fu) != l->rx_sn) {
        rx_abort(l);   /* wrong sequence number: the message is lost */
        return FH_OK;
    }
    const uint16_t left = (uint16_t)(l->rx_len - l->rx_got);
    const uint16_t n = left < CF_DATA ? left : CF_DATA;
    if (f->dlc < n + 1u) {
        rx_abort(l);
        return FH_OK;
    }
    memcpy(&l->rx_buf[l->rx_got], &f->data[1], n);
    l->rx_got = (uint16_t)(l->rx_got + n);
    l->rx_sn = (uint8_t)((l->rx_sn + 1u) & 0x0Fu);
    l->rx_deadline_ns = now_ns + ISOTP_N_CR_NS;
    if (l->rx_got == l->rx_len) {
        l->rx_state = ISOTP_RX_DONE;
        l->counters.rx_done++;
        return FH_OK;
    }
    if (l->cfg.block_size != 0u && --l->rx_bs_left == 0u) {
        l->rx_bs_left = l->cfg.block_size;
        return send_fc(l, FC_CTS);
    }
    return FH_OK;
}

static void tx_abort(struct isotp_link *l)
{
    l->tx_state = ISOTP_TX_IDLE;
    l->counters.tx_aborted++;
}

static int on_fc(struct isotp_link *l, const struct fh_can_frame *f, uint64_t now_ns)
{
    if (l->tx_state != ISOTP_TX_WAIT_FC || f->dlc < 3u) {
        l->counters.ignored++;
        return FH_OK;
    }
    switch (f->data[0] & 0x0Fu) {
    case FC_CTS:
        l->tx_bs = f->data[1];
        l->tx_bs_left = f->data[1];
        l->tx_st_min_ns = isotp_st_min_ns(f->data[2]);
        l->tx_wft = 0u;
        l->tx_state = ISOTP_TX_SENDING;
        l->tx_next_ns = now_ns;
        return isotp_poll(l, now_ns);
    case FC_WAIT:
        if (++l->tx_wft > ISOTP_MAX_WFT) {
            tx_abort(l);
        } else {
            l->tx_deadline_ns = now_ns + ISOTP_N_BS_NS;
        }
        return FH_OK;
    default:   /* overflow or reserved: the peer cannot take it */
        tx_abort(l);
        return FH_OK;
    }
}

int isotp_on_frame(struct isotp_link *l, const struct fh_can_frame *f, uint64_t now_ns)
{
    if (l == NULL || f == NULL) {
        return FH_ERR_INVAL;
    }
    if (f->id != l->cfg.rx_id || f->dlc == 0u || f->dlc > FH_CAN_MAX_DLC) {
        return FH_OK;
    }
    switch (f->data[0] >> 4) {
    case PCI_SF: return on_sf(l, f);
    case PCI_FF: return on_ff(l, f, now_ns);
    case PCI_CF: return on_cf(l, f, now_ns);
    case PCI_FC: return on_fc(l, f, now_ns);
    default:
        l->counters.ignored++;
        return FH_OK;
    }
}

int isotp_poll(struct isotp_link *l, uint64_t now_ns)
{
    if (l == NULL) {
        return FH_ERR_INVAL;
    }
    if (l->rx_state == ISOTP_RX_BUSY && now_ns >= l->rx_deadline_ns) {
        l->rx_state = ISOTP_RX_IDLE;
        l->counters.rx_timeouts++;
    }
    if (l->tx_state == ISOTP_TX_WAIT_FC && now_ns >= l->tx_deadline_ns) {
        l->tx_state = ISOTP_TX_IDLE;
        l->counters.tx_timeouts++;
    }
    while (l->tx_state == ISOTP_TX_SENDING && now_ns >= l->tx_next_ns) {
        uint8_t cf[FH_CAN_MAX_DLC];
        const uint16_t left = (uint16_t)(l->tx_len - l->tx_sent);
        const uint8_t n = (uint8_t)(left < CF_DATA ? left : CF_DATA);
        cf[0] = (uint8_t)((PCI_CF << 4) | l->tx_sn);
        memcpy(&cf[1], &l->tx_buf[l->tx_sent], n);
        const int err = send_raw(l, cf, (uint8_t)(n + 1u));
        if (err == FH_ERR_FULL) {
            return FH_OK;   /* the controller is busy: the same frame goes next poll */
        }
        if (err != FH_OK) {
            tx_abort(l);
            return err;
        }
        l->tx_sent = (uint16_t)(l->tx_sent + n);
        l->tx_sn = (uint8_t)((l->tx_sn + 1u) & 0x0Fu);
        if (l->tx_sent == l->tx_len) {
            l->tx_state = ISOTP_TX_IDLE;
            l->counters.tx_done++;
        } else if (l->tx_bs != 0u && --l->tx_bs_left == 0u) {
            l->tx_state = ISOTP_TX_WAIT_FC;
            l->tx_deadline_ns = now_ns + ISOTP_N_BS_NS;
        } else {
            l->tx_next_ns = now_ns + l->tx_st_min_ns;
        }
    }
    return FH_OK;
}

int isotp_send(struct isotp_link *l, const uint8_t *data, uint16_t len, uint64_t now_ns)
{
    if (l == NULL || data == NULL || len == 0u) {
        return FH_ERR_INVAL;
    }
    if (len > l->tx_cap) {
        return FH_ERR_RANGE;
    }
    if (l->tx_state != ISOTP_TX_IDLE) {
        tx_abort(l);
    }
    if (len <= SF_MAX) {
        uint8_t sf[FH_CAN_MAX_DLC];
        sf[0] = (uint8_t)len;
        memcpy(&sf[1], data, len);
        const int err = send_raw(l, sf, (uint8_t)(len + 1u));
        if (err == FH_OK) {
            l->counters.tx_done++;
        }
        return err;
    }
    memcpy(l->tx_buf, data, len);
    l->tx_len = len;
    uint8_t ff[FH_CAN_MAX_DLC];
    uint8_t head = FF_HEAD;
    if (len <= ISOTP_FF12_MAX) {
        ff[0] = (uint8_t)((PCI_FF << 4) | (len >> 8));
        ff[1] = (uint8_t)(len & 0xFFu);
    } else {
        ff[0] = (uint8_t)(PCI_FF << 4);
        ff[1] = 0u;
        ff[2] = 0u;
        ff[3] = 0u;
        ff[4] = (uint8_t)(len >> 8);
        ff[5] = (uint8_t)(len & 0xFFu);
        head = FF_ESC_HEAD;
    }
    const uint8_t n = (uint8_t)(FH_CAN_MAX_DLC - head);
    memcpy(&ff[head], data, n);
    const int err = send_raw(l, ff, FH_CAN_MAX_DLC);
    if (err != FH_OK) {
        return err;
    }
    l->tx_sent = n;
    l->tx_sn = 1u;
    l->tx_wft = 0u;
    l->tx_state = ISOTP_TX_WAIT_FC;
    l->tx_deadline_ns = now_ns + ISOTP_N_BS_NS;
    return FH_OK;
}

const uint8_t *isotp_rx_message(const struct isotp_link *l, uint16_t *len)
{
    if (l == NULL || l->rx_state != ISOTP_RX_DONE) {
        return NULL;
    }
    if (len != NULL) {
        *len = l->rx_len;
    }
    return l->rx_buf;
}

void isotp_rx_release(struct isotp_link *l)
{
    if (l != NULL && l->rx_state == ISOTP_RX_DONE) {
        l->rx_state = ISOTP_RX_IDLE;
    }
}

bool isotp_tx_busy(const struct isotp_link *l)
{
    return l != NULL && l->tx_state != ISOTP_TX_IDLE;
}
