#include "drive_uds_hooks.h"

#include "drive.h"

uint8_t drive_hook_session_check(void *ctx, uint8_t session)
{
    return drive_uds_session_check(ctx, session);
}

uint8_t drive_hook_read_did(void *ctx, uint16_t did, uint8_t *out, uint16_t cap, uint16_t *len)
{
    return drive_uds_read_did(ctx, did, out, cap, len);
}

uint8_t drive_hook_write_did(void *ctx, uint16_t did, const uint8_t *data, uint16_t len)
{
    return drive_uds_write_did(ctx, did, data, len);
}
