/* forcehil: the firmware's one error enum (hand-written and wrapped generated code). */
#ifndef FH_ERR_H
#define FH_ERR_H

/*
 * Every function that can fail returns 0 or one of these negative codes. They are
 * firmware-internal; wire codes (drive fault codes, UDS NRCs) are kept separately,
 * verbatim from protocols/.
 */
enum fh_err {
    FH_OK = 0,
    FH_ERR_INVAL = -1,         /* NULL pointer or argument outside the function's domain */
    FH_ERR_RANGE = -2,         /* value outside its declared range */
    FH_ERR_PARSE = -3,         /* text that is not a number / not `name = value` */
    FH_ERR_UNKNOWN_KEY = -4,   /* parameter name not in the table */
    FH_ERR_NOT_SUPPORTED = -5, /* optional HAL op not provided */
    FH_ERR_TIMEOUT = -6,       /* nothing received within the timeout (not a failure) */
    FH_ERR_IO = -7,            /* the port's device failed */
    FH_ERR_DLC = -8,           /* frame length does not match the message */
    FH_ERR_ID = -9,            /* identifier is not this message of this node */
    FH_ERR_NO_DEVICE = -10,    /* interface missing */
    FH_ERR_FULL = -11,         /* queue or buffer full */
    FH_ERR_NOT_WHOLE = -12,    /* int parameter given a fractional value */
    FH_ERR_STATE = -13,        /* call not allowed in the current state */
    FH_ERR_CRC = -14           /* frame fails its E2E CRC (protocols/e2e.toml) */
};

/** Short name of a code, for logs. Never NULL. */
const char *fh_err_str(int err);

#endif
