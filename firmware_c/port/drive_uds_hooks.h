/*
 * forcehil port: the drive's UDS entry points in the shape of boot_uds_app's hooks
 * (ctx is the struct drive *), for the ports' main programs.
 */
#ifndef FH_DRIVE_UDS_HOOKS_H
#define FH_DRIVE_UDS_HOOKS_H

#include <stdint.h>

uint8_t drive_hook_session_check(void *ctx, uint8_t session);
uint8_t drive_hook_read_did(void *ctx, uint16_t did, uint8_t *out, uint16_t cap, uint16_t *len);
uint8_t drive_hook_write_did(void *ctx, uint16_t did, const uint8_t *data, uint16_t len);

#endif
