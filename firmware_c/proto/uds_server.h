/*
 * forcehil proto: a UDS (ISO 14229-1) server on one ISO-TP link, for raw frames and no
 * OS. It owns the protocol: sessions and their S3 timeout, SecurityAccess (seed/key,
 * attempt limit and delay, persisted through ops), the order and counters of a
 * download, response pending for long operations, and every negative response. What
 * a data identifier, a routine or a download means is the application's (ops).
 *
 * Op results are NRCs (enum uds_nrc): UDS_NRC_OK for a positive response;
 * UDS_NRC_RESPONSE_PENDING from routine_start or download_exit means "started, not
 * finished": the server answers 0x78 (again every UDS_PENDING_RESEND_MS) and calls
 * pending_poll until it returns something else.
 */
#ifndef FH_UDS_SERVER_H
#define FH_UDS_SERVER_H

#include <stdbool.h>
#include <stdint.h>

#include "isotp.h"
#include "uds_ids.h"
#include "uds_nrc.h"

enum uds_session {
    UDS_SESSION_DEFAULT = 0x01,
    UDS_SESSION_PROGRAMMING = 0x02,
    UDS_SESSION_EXTENDED = 0x03
};

enum uds_sid {
    UDS_SID_DIAGNOSTIC_SESSION_CONTROL = 0x10,
    UDS_SID_ECU_RESET = 0x11,
    UDS_SID_READ_DATA_BY_IDENTIFIER = 0x22,
    UDS_SID_SECURITY_ACCESS = 0x27,
    UDS_SID_WRITE_DATA_BY_IDENTIFIER = 0x2E,
    UDS_SID_ROUTINE_CONTROL = 0x31,
    UDS_SID_REQUEST_DOWNLOAD = 0x34,
    UDS_SID_TRANSFER_DATA = 0x36,
    UDS_SID_REQUEST_TRANSFER_EXIT = 0x37,
    UDS_SID_TESTER_PRESENT = 0x3E
};

#define UDS_NEGATIVE_RESPONSE 0x7Fu
/* The maxNumberOfBlockLength this build announces and its request, response and ISO-TP
 * buffers' size: protocols/uds.toml's UDS_MAX_BLOCK_LEN, or a port's own (the MCU's
 * UDS_MAX_BLOCK_LEN_MCU, for its RAM), set for every file of the build. */
#ifndef FH_UDS_BLOCK_LEN
#define FH_UDS_BLOCK_LEN UDS_MAX_BLOCK_LEN
#endif
#define UDS_BUF_LEN FH_UDS_BLOCK_LEN

struct uds_server_ops {
    /* All optional; a NULL op makes its service answer serviceNotSupported / out of range. */
    uint8_t (*session_check)(void *ctx, uint8_t session);   /* may refuse, e.g. 0x22 */
    void (*session_ended)(void *ctx);                       /* left a non-default session */
    uint8_t (*read_did)(void *ctx, uint16_t did, uint8_t *out, uint16_t cap, uint16_t *len);
    uint8_t (*write_did)(void *ctx, uint16_t did, const uint8_t *data, uint16_t len);
    /* UDS_NRC_OK, or the NRC that refuses SecurityAccess (no random source, no secret) */
    uint8_t (*make_seed)(void *ctx, uint8_t seed[UDS_SEED_LEN]);
    uint8_t (*compute_key)(void *ctx, const uint8_t seed[UDS_SEED_LEN], uint8_t key[UDS_KEY_LEN]);
    uint8_t (*load_attempts)(void *ctx);                    /* failed keys so far */
    void (*store_attempts)(void *ctx, uint8_t attempts);
    uint8_t (*routine_start)(void *ctx, uint16_t rid, const uint8_t *opt, uint16_t opt_len,
                             uint8_t *out, uint16_t cap, uint16_t *len);
    uint8_t (*routine_results)(void *ctx, uint16_t rid, uint8_t *out, uint16_t cap,
                               uint16_t *len);
    uint8_t (*pending_poll)(void *ctx, uint8_t *out, uint16_t cap, uint16_t *len);
    uint8_t (*download_start)(void *ctx, uint32_t address, uint32_t size);
    uint8_t (*download_write)(void *ctx, uint32_t offset, const uint8_t *data, uint16_t len);
    uint8_t (*download_exit)(void *ctx);
    void (*reset)(void *ctx, uint8_t reset_type);            /* after the response is out */
};

struct uds_server {
    struct isotp_link link;
    const struct uds_server_ops *ops;
    void *ctx;
    uint8_t rx_buf[UDS_BUF_LEN];
    uint8_t tx_buf[UDS_BUF_LEN];
    uint8_t resp[UDS_BUF_LEN];

    uint8_t session;
    uint64_t last_request_ns;
    bool unlocked, seed_sent;
    uint8_t seed[UDS_SEED_LEN];
    uint8_t attempts;
    bool delay_active;
    uint64_t delay_until_ns;

    bool dl_active;
    uint32_t dl_size, dl_received;
    uint8_t dl_next_counter, dl_last_counter;
    bool dl_any_block;

    bool pending;
    uint8_t pending_sid;
    uint16_t pending_prefix;     /* response bytes already formed (SID + echo) */
    uint64_t pending_sent_ns;
    int8_t reset_type;           /* -1 none; else run after the response is sent */
    bool functional;             /* handling a functional request: some NRCs stay silent */
};

/**
 * @retval 0 ready (attempts loaded; a delay pending from before a reset starts now)
 * @retval FH_ERR_INVAL NULL argument, or isotp_init() refused the link
 */
int uds_server_init(struct uds_server *s, const struct isotp_config *link_cfg,
                    const struct hal_can *can, const struct uds_server_ops *ops, void *ctx,
                    uint64_t now_ns);

/** Feed a received frame (others than the request id are ignored). @retval as isotp */
int uds_server_on_frame(struct uds_server *s, const struct fh_can_frame *f, uint64_t now_ns);

/**
 * Feed a frame received on the functional request id (UDS_FUNCTIONAL_REQUEST, every node):
 * a single frame with TesterPresent, DiagnosticSessionControl or ReadDataByIdentifier is
 * answered on this node's response id; anything else, and the negative responses ISO
 * 14229-1 keeps silent for functional requests, get no answer.
 * @retval 0 handled or ignored
 * @retval FH_ERR_INVAL NULL argument
 * @retval other the send error of the response
 */
int uds_server_on_functional(struct uds_server *s, const struct fh_can_frame *f,
                             uint64_t now_ns);

/** Timeouts, pending operations, consecutive frames, deferred reset. @retval as isotp */
int uds_server_poll(struct uds_server *s, uint64_t now_ns);

#endif
