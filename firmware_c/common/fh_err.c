#include "fh_err.h"

const char *fh_err_str(int err)
{
    switch (err) {
    case FH_OK: return "ok";
    case FH_ERR_INVAL: return "invalid argument";
    case FH_ERR_RANGE: return "out of range";
    case FH_ERR_PARSE: return "parse error";
    case FH_ERR_UNKNOWN_KEY: return "unknown key";
    case FH_ERR_NOT_SUPPORTED: return "not supported";
    case FH_ERR_TIMEOUT: return "timeout";
    case FH_ERR_IO: return "i/o error";
    case FH_ERR_DLC: return "wrong frame length";
    case FH_ERR_ID: return "wrong identifier";
    case FH_ERR_NO_DEVICE: return "no such device";
    case FH_ERR_FULL: return "full";
    case FH_ERR_NOT_WHOLE: return "not a whole number";
    case FH_ERR_STATE: return "wrong state";
    case FH_ERR_CRC: return "E2E CRC mismatch";
    default: return "unknown error";
    }
}
