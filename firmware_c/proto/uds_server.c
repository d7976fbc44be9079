#include "uds_server.h"

#include <string.h>

#define MS_NS 1000000ull
#define SUPPRESS_POS 0x80u
#define SESS_BIT(s) (1u << (s))
#define ALL_SESSIONS (SESS_BIT(UDS_SESSION_DEFAULT) | SESS_BIT(UDS_SESSION_PROGRAMMING) | \
                      SESS_BIT(UDS_SESSION_EXTENDED))

const char *uds_nrc_str(uint8_t nrc)
{
    switch (nrc) {
    case UDS_NRC_OK: return "positiveResponse";
    case UDS_NRC_GENERAL_REJECT: return "generalReject";
    case UDS_NRC_SERVICE_NOT_SUPPORTED: return "serviceNotSupported";
    case UDS_NRC_SUB_FUNCTION_NOT_SUPPORTED: return "subFunctionNotSupported";
    case UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT:
        return "incorrectMessageLengthOrInvalidFormat";
    case UDS_NRC_RESPONSE_TOO_LONG: return "responseTooLong";
    case UDS_NRC_BUSY_REPEAT_REQUEST: return "busyRepeatRequest";
    case UDS_NRC_CONDITIONS_NOT_CORRECT: return "conditionsNotCorrect";
    case UDS_NRC_REQUEST_SEQUENCE_ERROR: return "requestSequenceError";
    case UDS_NRC_REQUEST_OUT_OF_RANGE: return "requestOutOfRange";
    case UDS_NRC_SECURITY_ACCESS_DENIED: return "securityAccessDenied";
    case UDS_NRC_INVALID_KEY: return "invalidKey";
    case UDS_NRC_EXCEEDED_NUMBER_OF_ATTEMPTS: return "exceedNumberOfAttempts";
    case UDS_NRC_REQUIRED_TIME_DELAY_NOT_EXPIRED: return "requiredTimeDelayNotExpired";
    case UDS_NRC_UPLOAD_DOWNLOAD_NOT_ACCEPTED: return "uploadDownloadNotAccepted";
    case UDS_NRC_TRANSFER_DATA_SUSPENDED: return "transferDataSuspended";
    case UDS_NRC_GENERAL_PROGRAMMING_FAILURE: return "generalProgrammingFailure";
    case UDS_NRC_WRONG_BLOCK_SEQUENCE_COUNTER: return "wrongBlockSequenceCounter";
    case UDS_NRC_RESPONSE_PENDING: return "requestCorrectlyReceived-ResponsePending";
    case UDS_NRC_SUB_FUNCTION_NOT_SUPPORTED_IN_ACTIVE_SESSION:
        return "subFunctionNotSupportedInActiveSession";
    case UDS_NRC_SERVICE_NOT_SUPPORTED_IN_ACTIVE_SESSION:
        return "serviceNotSupportedInActiveSession";
    default: return "unknown";
    }
}

static uint32_t get_be(const uint8_t *p, unsigned n)
{
    uint32_t v = 0;
    for (unsigned i = 0; i < n; i++) {
        v = (v << 8) | p[i];
    }
    return v;
}

static void put_be16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v >> 8);
    p[1] = (uint8_t)v;
}

int uds_server_init(struct uds_server *s, const struct isotp_config *link_cfg,
                    const struct hal_can *can, const struct uds_server_ops *ops, void *ctx,
                    uint64_t now_ns)
{
    if (s == NULL || link_cfg == NULL || can == NULL || ops == NULL) {
        return FH_ERR_INVAL;
    }
    memset(s, 0, sizeof *s);
    const int err = isotp_init(&s->link, link_cfg, can, s->rx_buf, sizeof s->rx_buf, s->tx_buf,
                               sizeof s->tx_buf);
    if (err != FH_OK) {
        return err;
    }
    s->ops = ops;
    s->ctx = ctx;
    s->session = UDS_SESSION_DEFAULT;
    s->reset_type = -1;
    s->attempts = ops->load_attempts != NULL ? ops->load_attempts(ctx) : 0u;
    if (s->attempts >= UDS_MAX_ATTEMPTS) {
        /* The limit was reached before a reset: the delay runs again from power-up. */
        s->delay_active = true;
        s->delay_until_ns = now_ns + UDS_DELAY_MS * MS_NS;
    }
    return FH_OK;
}

static int send_resp(struct uds_server *s, uint16_t len, uint64_t now_ns)
{
    return isotp_send(&s->link, s->resp, len, now_ns);
}

/* ISO 14229-1 7.5: to a functional request these negative responses are not sent. */
static bool nrc_silent_functionally(uint8_t nrc)
{
    return nrc == UDS_NRC_SERVICE_NOT_SUPPORTED || nrc == UDS_NRC_SUB_FUNCTION_NOT_SUPPORTED ||
           nrc == UDS_NRC_REQUEST_OUT_OF_RANGE ||
           nrc == UDS_NRC_SUB_FUNCTION_NOT_SUPPORTED_IN_ACTIVE_SESSION ||
           nrc == UDS_NRC_SERVICE_NOT_SUPPORTED_IN_ACTIVE_SESSION;
}

static int send_nrc(struct uds_server *s, uint8_t sid, uint8_t nrc, uint64_t now_ns)
{
    if (s->functional && nrc_silent_functionally(nrc)) {
        return FH_OK;
    }
    const uint8_t r[3] = { UDS_NEGATIVE_RESPONSE, sid, nrc };
    return isotp_send(&s->link, r, sizeof r, now_ns);
}

static void end_programming(struct uds_server *s)
{
    s->unlocked = false;
    s->seed_sent = false;
    s->dl_active = false;
    if (s->ops->session_ended != NULL) {
        s->ops->session_ended(s->ctx);
    }
}

static uint8_t allowed_sessions(uint8_t sid)
{
    switch (sid) {
    case UDS_SID_DIAGNOSTIC_SESSION_CONTROL:
    case UDS_SID_ECU_RESET:
    case UDS_SID_READ_DATA_BY_IDENTIFIER:
    case UDS_SID_TESTER_PRESENT:
        return ALL_SESSIONS;
    case UDS_SID_SECURITY_ACCESS:
        return SESS_BIT(UDS_SESSION_PROGRAMMING) | SESS_BIT(UDS_SESSION_EXTENDED);
    case UDS_SID_WRITE_DATA_BY_IDENTIFIER:
        return SESS_BIT(UDS_SESSION_EXTENDED);
    case UDS_SID_ROUTINE_CONTROL:
    case UDS_SID_REQUEST_DOWNLOAD:
    case UDS_SID_TRANSFER_DATA:
    case UDS_SID_REQUEST_TRANSFER_EXIT:
        return SESS_BIT(UDS_SESSION_PROGRAMMING);
    default:
        return 0u;
    }
}

/* Each handler fills s->resp and returns its length through *len, or returns an NRC. */

static uint8_t do_session(struct uds_server *s, const uint8_t *req, uint16_t n, uint16_t *len)
{
    if (n != 2u) {
        return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
    }
    const uint8_t sess = req[1] & 0x7Fu;
    if (sess != UDS_SESSION_DEFAULT && sess != UDS_SESSION_PROGRAMMING &&
        sess != UDS_SESSION_EXTENDED) {
        return UDS_NRC_SUB_FUNCTION_NOT_SUPPORTED;
    }
    if (s->ops->session_check != NULL) {
        const uint8_t nrc = s->ops->session_check(s->ctx, sess);
        if (nrc != UDS_NRC_OK) {
            return nrc;
        }
    }
    if (sess != s->session || sess == UDS_SESSION_DEFAULT) {
        /* Any session change relocks security and drops a download (ISO 14229-1 7.2). */
        if (s->session != UDS_SESSION_DEFAULT) {
            end_programming(s);
        }
        s->unlocked = false;
        s->seed_sent = false;
        s->session = sess;
    }
    s->resp[1] = sess;
    put_be16(&s->resp[2], UDS_P2_MS);
    put_be16(&s->resp[4], (uint16_t)(UDS_P2_STAR_MS / 10u));
    *len = 6u;
    return UDS_NRC_OK;
}

static uint8_t do_reset(struct uds_server *s, const uint8_t *req, uint16_t n, uint16_t *len)
{
    if (n != 2u) {
        return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
    }
    const uint8_t type = req[1] & 0x7Fu;
    if ((type != 0x01u && type != 0x03u) || s->ops->reset == NULL) {
        return UDS_NRC_SUB_FUNCTION_NOT_SUPPORTED;
    }
    s->reset_type = (int8_t)type;
    s->resp[1] = type;
    *len = 2u;
    return UDS_NRC_OK;
}

static bool keys_equal(const uint8_t *a, const uint8_t *b, unsigned n)
{
    uint8_t diff = 0;   /* constant time: no early exit on the first wrong byte */
    for (unsigned i = 0; i < n; i++) {
        diff |= (uint8_t)(a[i] ^ b[i]);
    }
    return diff == 0u;
}

static uint8_t do_security(struct uds_server *s, const uint8_t *req, uint16_t n, uint16_t *len,
                           uint64_t now_ns)
{
    if (n < 2u) {
        return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
    }
    const uint8_t sub = req[1] & 0x7Fu;
    if (sub != UDS_LEVEL && sub != UDS_LEVEL + 1u) {
        return UDS_NRC_SUB_FUNCTION_NOT_SUPPORTED;
    }
    if (s->ops->make_seed == NULL || s->ops->compute_key == NULL) {
        return UDS_NRC_SUB_FUNCTION_NOT_SUPPORTED;
    }
    if (s->delay_active && now_ns < s->delay_until_ns) {
        return UDS_NRC_REQUIRED_TIME_DELAY_NOT_EXPIRED;
    }
    s->delay_active = false;
    s->resp[1] = sub;
    if (sub == UDS_LEVEL) {
        if (n != 2u) {
            return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
        }
        if (s->unlocked) {
            memset(&s->resp[2], 0, UDS_SEED_LEN);   /* already unlocked: zero seed */
        } else {
            s->seed_sent = false;
            const uint8_t nrc = s->ops->make_seed(s->ctx, s->seed);
            if (nrc != UDS_NRC_OK) {
                return nrc;   /* no seed, no key: refused, never a constant */
            }
            s->seed_sent = true;
            memcpy(&s->resp[2], s->seed, UDS_SEED_LEN);
        }
        *len = 2u + UDS_SEED_LEN;
        return UDS_NRC_OK;
    }
    if (n != 2u + UDS_KEY_LEN) {
        return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
    }
    if (!s->seed_sent) {
        return UDS_NRC_REQUEST_SEQUENCE_ERROR;
    }
    s->seed_sent = false;   /* one key per seed */
    uint8_t key[UDS_KEY_LEN];
    const uint8_t knrc = s->ops->compute_key(s->ctx, s->seed, key);
    if (knrc != UDS_NRC_OK) {
        return knrc;
    }
    if (keys_equal(key, &req[2], UDS_KEY_LEN)) {
        s->unlocked = true;
        if (s->attempts != 0u) {
            s->attempts = 0u;
            if (s->ops->store_attempts != NULL) {
                s->ops->store_attempts(s->ctx, 0u);
            }
        }
        *len = 2u;
        return UDS_NRC_OK;
    }
    if (s->attempts < 0xFFu) {
        s->attempts++;
    }
    if (s->ops->store_attempts != NULL) {
        s->ops->store_attempts(s->ctx, s->attempts);
    }
    if (s->attempts >= UDS_MAX_ATTEMPTS) {
        s->delay_active = true;
        s->delay_until_ns = now_ns + UDS_DELAY_MS * MS_NS;
        return UDS_NRC_EXCEEDED_NUMBER_OF_ATTEMPTS;
    }
    return UDS_NRC_INVALID_KEY;
}

static uint8_t do_rdbi(struct uds_server *s, const uint8_t *req, uint16_t n, uint16_t *len)
{
    if (n < 3u || (n - 1u) % 2u != 0u) {
        return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
    }
    uint16_t out = 1u;
    for (uint16_t i = 1u; i < n; i = (uint16_t)(i + 2u)) {
        const uint16_t did = (uint16_t)get_be(&req[i], 2u);
        if (out + 2u > sizeof s->resp) {
            return UDS_NRC_RESPONSE_TOO_LONG;
        }
        put_be16(&s->resp[out], did);
        out = (uint16_t)(out + 2u);
        uint16_t dlen = 0;
        if (did == UDS_DID_ACTIVE_SESSION) {
            if (out + 1u > sizeof s->resp) {
                return UDS_NRC_RESPONSE_TOO_LONG;
            }
            s->resp[out] = s->session;
            dlen = 1u;
        } else {
            if (s->ops->read_did == NULL) {
                return UDS_NRC_REQUEST_OUT_OF_RANGE;
            }
            const uint8_t nrc = s->ops->read_did(s->ctx, did, &s->resp[out],
                                                 (uint16_t)(sizeof s->resp - out), &dlen);
            if (nrc != UDS_NRC_OK) {
                return nrc;
            }
        }
        out = (uint16_t)(out + dlen);
    }
    *len = out;
    return UDS_NRC_OK;
}

static uint8_t do_wdbi(struct uds_server *s, const uint8_t *req, uint16_t n, uint16_t *len)
{
    if (n < 4u) {
        return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
    }
    if (s->ops->write_did == NULL) {
        return UDS_NRC_REQUEST_OUT_OF_RANGE;
    }
    const uint16_t did = (uint16_t)get_be(&req[1], 2u);
    const uint8_t nrc = s->ops->write_did(s->ctx, did, &req[3], (uint16_t)(n - 3u));
    if (nrc != UDS_NRC_OK) {
        return nrc;
    }
    put_be16(&s->resp[1], did);
    *len = 3u;
    return UDS_NRC_OK;
}

static uint8_t do_routine(struct uds_server *s, const uint8_t *req, uint16_t n, uint16_t *len)
{
    if (n < 4u) {
        return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
    }
    const uint8_t sub = req[1] & 0x7Fu;
    if (sub != 0x01u && sub != 0x03u) {
        return UDS_NRC_SUB_FUNCTION_NOT_SUPPORTED;
    }
    if (!s->unlocked) {
        return UDS_NRC_SECURITY_ACCESS_DENIED;
    }
    const uint16_t rid = (uint16_t)get_be(&req[2], 2u);
    s->resp[1] = sub;
    put_be16(&s->resp[2], rid);
    uint16_t dlen = 0;
    uint8_t nrc;
    if (sub == 0x01u) {
        nrc = s->ops->routine_start == NULL
                  ? UDS_NRC_REQUEST_OUT_OF_RANGE
                  : s->ops->routine_start(s->ctx, rid, &req[4], (uint16_t)(n - 4u), &s->resp[4],
                                          (uint16_t)(sizeof s->resp - 4u), &dlen);
    } else {
        if (n != 4u) {
            return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
        }
        nrc = s->ops->routine_results == NULL
                  ? UDS_NRC_REQUEST_OUT_OF_RANGE
                  : s->ops->routine_results(s->ctx, rid, &s->resp[4],
                                            (uint16_t)(sizeof s->resp - 4u), &dlen);
    }
    *len = (uint16_t)(4u + dlen);
    return nrc;
}

static uint8_t do_request_download(struct uds_server *s, const uint8_t *req, uint16_t n,
                                   uint16_t *len)
{
    if (n < 3u) {
        return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
    }
    const unsigned size_len = req[2] >> 4, addr_len = req[2] & 0x0Fu;
    if (n != 3u + size_len + addr_len) {
        return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
    }
    if (req[1] != 0x00u || size_len == 0u || size_len > 4u || addr_len == 0u || addr_len > 4u) {
        return UDS_NRC_REQUEST_OUT_OF_RANGE;   /* compression/encryption, or format */
    }
    if (!s->unlocked) {
        return UDS_NRC_SECURITY_ACCESS_DENIED;
    }
    if (s->dl_active) {
        return UDS_NRC_CONDITIONS_NOT_CORRECT;
    }
    const uint32_t addr = get_be(&req[3], addr_len);
    const uint32_t size = get_be(&req[3 + addr_len], size_len);
    if (s->ops->download_start == NULL) {
        return UDS_NRC_UPLOAD_DOWNLOAD_NOT_ACCEPTED;
    }
    const uint8_t nrc = s->ops->download_start(s->ctx, addr, size);
    if (nrc != UDS_NRC_OK) {
        return nrc;
    }
    s->dl_active = true;
    s->dl_size = size;
    s->dl_received = 0u;
    s->dl_next_counter = 1u;
    s->dl_any_block = false;
    s->resp[1] = 0x20u;   /* maxNumberOfBlockLength in 2 bytes */
    put_be16(&s->resp[2], FH_UDS_BLOCK_LEN);
    *len = 4u;
    return UDS_NRC_OK;
}

static uint8_t do_transfer(struct uds_server *s, const uint8_t *req, uint16_t n, uint16_t *len)
{
    if (!s->dl_active) {
        return UDS_NRC_REQUEST_SEQUENCE_ERROR;
    }
    if (n < 2u || n > FH_UDS_BLOCK_LEN) {
        return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
    }
    const uint8_t counter = req[1];
    s->resp[1] = counter;
    *len = 2u;
    if (s->dl_any_block && counter == s->dl_last_counter) {
        return UDS_NRC_OK;   /* a repeat (our response was lost): accepted, not rewritten */
    }
    if (counter != s->dl_next_counter) {
        return UDS_NRC_WRONG_BLOCK_SEQUENCE_COUNTER;
    }
    const uint16_t dlen = (uint16_t)(n - 2u);
    if (dlen == 0u || dlen > s->dl_size - s->dl_received) {
        return UDS_NRC_REQUEST_OUT_OF_RANGE;   /* more than RequestDownload announced */
    }
    if (s->ops->download_write == NULL) {
        return UDS_NRC_GENERAL_PROGRAMMING_FAILURE;
    }
    const uint8_t nrc = s->ops->download_write(s->ctx, s->dl_received, &req[2], dlen);
    if (nrc != UDS_NRC_OK) {
        return nrc;
    }
    s->dl_received += dlen;
    s->dl_last_counter = counter;
    s->dl_any_block = true;
    s->dl_next_counter = (uint8_t)(counter + 1u);   /* 0xFF wraps to 0x00 */
    return UDS_NRC_OK;
}

static uint8_t do_transfer_exit(struct uds_server *s, uint16_t n, uint16_t *len)
{
    if (!s->dl_active) {
        return UDS_NRC_REQUEST_SEQUENCE_ERROR;
    }
    if (n != 1u) {
        return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
    }
    if (s->dl_received != s->dl_size) {
        return UDS_NRC_REQUEST_SEQUENCE_ERROR;   /* data missing: keep the download open */
    }
    *len = 1u;
    const uint8_t nrc = s->ops->download_exit != NULL ? s->ops->download_exit(s->ctx)
                                                      : UDS_NRC_OK;
    if (nrc == UDS_NRC_OK || nrc == UDS_NRC_RESPONSE_PENDING) {
        s->dl_active = false;
    }
    return nrc;
}

static uint8_t do_tester_present(uint8_t *resp, const uint8_t *req, uint16_t n, uint16_t *len)
{
    if (n != 2u) {
        return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
    }
    if ((req[1] & 0x7Fu) != 0u) {
        return UDS_NRC_SUB_FUNCTION_NOT_SUPPORTED;
    }
    resp[1] = 0u;   /* zeroSubFunction, echoed */
    *len = 2u;
    return UDS_NRC_OK;
}

/* The services of ISO 14229-1 with a sub-function byte, whose bit 7 suppresses the
 * positive response (suppressPosRspMsgIndicationBit). */
static bool has_suppress_bit(uint8_t sid)
{
    return sid == UDS_SID_DIAGNOSTIC_SESSION_CONTROL || sid == UDS_SID_ECU_RESET ||
           sid == UDS_SID_SECURITY_ACCESS || sid == UDS_SID_ROUTINE_CONTROL ||
           sid == UDS_SID_TESTER_PRESENT;
}

static int handle(struct uds_server *s, const uint8_t *req, uint16_t n, uint64_t now_ns)
{
    const uint8_t sid = req[0];
    s->last_request_ns = now_ns;
    if (s->pending) {
        return send_nrc(s, sid, UDS_NRC_BUSY_REPEAT_REQUEST, now_ns);
    }
    const uint8_t allowed = allowed_sessions(sid);
    if (allowed == 0u) {
        return send_nrc(s, sid, UDS_NRC_SERVICE_NOT_SUPPORTED, now_ns);
    }
    if ((allowed & SESS_BIT(s->session)) == 0u) {
        return send_nrc(s, sid, UDS_NRC_SERVICE_NOT_SUPPORTED_IN_ACTIVE_SESSION, now_ns);
    }
    uint16_t len = 1u;
    uint8_t nrc;
    s->resp[0] = (uint8_t)(sid + 0x40u);
    switch (sid) {
    case UDS_SID_DIAGNOSTIC_SESSION_CONTROL: nrc = do_session(s, req, n, &len); break;
    case UDS_SID_ECU_RESET: nrc = do_reset(s, req, n, &len); break;
    case UDS_SID_SECURITY_ACCESS: nrc = do_security(s, req, n, &len, now_ns); break;
    case UDS_SID_READ_DATA_BY_IDENTIFIER: nrc = do_rdbi(s, req, n, &len); break;
    case UDS_SID_WRITE_DATA_BY_IDENTIFIER: nrc = do_wdbi(s, req, n, &len); break;
    case UDS_SID_ROUTINE_CONTROL: nrc = do_routine(s, req, n, &len); break;
    case UDS_SID_REQUEST_DOWNLOAD: nrc = do_request_download(s, req, n, &len); break;
    case UDS_SID_TRANSFER_DATA: nrc = do_transfer(s, req, n, &len); break;
    case UDS_SID_REQUEST_TRANSFER_EXIT: nrc = do_transfer_exit(s, n, &len); break;
    default: nrc = do_tester_present(s->resp, req, n, &len); break;
    }
    if (nrc == UDS_NRC_RESPONSE_PENDING) {
        s->pending = true;
        s->pending_sid = sid;
        s->pending_prefix = len;
        s->pending_sent_ns = now_ns;
        return send_nrc(s, sid, UDS_NRC_RESPONSE_PENDING, now_ns);
    }
    if (nrc != UDS_NRC_OK) {
        s->reset_type = -1;
        return send_nrc(s, sid, nrc, now_ns);
    }
    if (n >= 2u && has_suppress_bit(sid) && (req[1] & SUPPRESS_POS) != 0u) {
        return FH_OK;
    }
    return send_resp(s, len, now_ns);
}

int uds_server_on_frame(struct uds_server *s, const struct fh_can_frame *f, uint64_t now_ns)
{
    if (s == NULL || f == NULL) {
        return FH_ERR_INVAL;
    }
    int err = isotp_on_frame(&s->link, f, now_ns);
    uint16_t n = 0;
    const uint8_t *req = isotp_rx_message(&s->link, &n);
    if (req != NULL) {
        const int herr = handle(s, req, n, now_ns);
        isotp_rx_release(&s->link);
        if (err == FH_OK) {
            err = herr;
        }
    }
    return err;
}

int uds_server_on_functional(struct uds_server *s, const struct fh_can_frame *f,
                             uint64_t now_ns)
{
    if (s == NULL || f == NULL) {
        return FH_ERR_INVAL;
    }
    /* Functional requests are single frames (ISO 15765-2 9.6.2); a longer one is not ours. */
    if (f->dlc < 2u || (f->data[0] >> 4) != 0u) {
        return FH_OK;
    }
    const uint8_t n = f->data[0] & 0x0Fu;
    if (n == 0u || n > f->dlc - 1u) {
        return FH_OK;
    }
    const uint8_t sid = f->data[1];
    if (sid != UDS_SID_TESTER_PRESENT && sid != UDS_SID_DIAGNOSTIC_SESSION_CONTROL &&
        sid != UDS_SID_READ_DATA_BY_IDENTIFIER) {
        return FH_OK;   /* not offered functionally: silence, as for an unknown service */
    }
    if (isotp_tx_busy(&s->link)) {
        return FH_OK;   /* a physical response is on its way; a tester repeats */
    }
    s->functional = true;
    const int err = handle(s, &f->data[1], n, now_ns);
    s->functional = false;
    return err;
}

int uds_server_poll(struct uds_server *s, uint64_t now_ns)
{
    if (s == NULL) {
        return FH_ERR_INVAL;
    }
    int err = isotp_poll(&s->link, now_ns);
    if (s->pending && s->ops->pending_poll != NULL) {
        uint16_t dlen = 0;
        const uint8_t nrc = s->ops->pending_poll(s->ctx, &s->resp[s->pending_prefix],
                                                 (uint16_t)(sizeof s->resp - s->pending_prefix),
                                                 &dlen);
        if (nrc != UDS_NRC_RESPONSE_PENDING) {
            s->pending = false;
            s->last_request_ns = now_ns;
            const int e = nrc == UDS_NRC_OK
                              ? send_resp(s, (uint16_t)(s->pending_prefix + dlen), now_ns)
                              : send_nrc(s, s->pending_sid, nrc, now_ns);
            if (err == FH_OK) {
                err = e;
            }
        } else if (now_ns - s->pending_sent_ns >= UDS_PENDING_RESEND_MS * MS_NS) {
            s->pending_sent_ns = now_ns;
            (void)send_nrc(s, s->pending_sid, UDS_NRC_RESPONSE_PENDING, now_ns);
        }
    }
    if (s->link.rx_state == ISOTP_RX_BUSY || isotp_tx_busy(&s->link)) {
        /* ISO 14229-2: S3 stands still while a request is being received or a response
         * sent, and starts again when that ends; a long TransferData on a busy bus took
         * more than 5 s and lost the programming session halfway through. N_Cr / N_Bs
         * end a stalled transfer. */
        s->last_request_ns = now_ns;
    }
    if (s->session != UDS_SESSION_DEFAULT && !s->pending &&
        now_ns - s->last_request_ns >= UDS_S3_MS * MS_NS) {
        /* S3 expired without TesterPresent: back to default, relocked. */
        end_programming(s);
        s->session = UDS_SESSION_DEFAULT;
    }
    if (s->reset_type >= 0 && !isotp_tx_busy(&s->link)) {
        const uint8_t type = (uint8_t)s->reset_type;
        s->reset_type = -1;
        s->ops->reset(s->ctx, type);
    }
    return err;
}
