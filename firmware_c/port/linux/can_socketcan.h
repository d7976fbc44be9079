/*
 * forcehil port/linux: SocketCAN raw socket as a hal_can. The only socket-facing file
 * is can_socketcan.c; this header exposes no socket types.
 */
#ifndef FH_CAN_SOCKETCAN_H
#define FH_CAN_SOCKETCAN_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "fh_can_frame.h"
#include "hal.h"

/* Frames taken from the socket in one recvmmsg while batching. A tester sending a
 * TransferData block with BS 0 / STmin 0 queues hundreds of frames faster than one
 * syscall (and one HPET clock read) per frame drains them under emulation; 64 empties a
 * typical backlog in one call. */
#define CAN_SOCKETCAN_RX_BATCH 64u
/* Room for recvmmsg's frames, iovecs and headers: 16 + 16 + 64 bytes a frame on LP64
 * (can_socketcan.c checks that they fit). */
#define CAN_SOCKETCAN_RX_SLOT_BYTES 96u

struct can_socketcan {
    int fd;
    uint32_t rx_timeout_us;   /* timeout currently set on the socket */
    int last_errno;           /* errno of the last failure, for messages */
    struct fh_can_frame rx[CAN_SOCKETCAN_RX_BATCH];   /* received, not yet handed out */
    unsigned rx_next, rx_count;
    bool batch;               /* recvmmsg instead of read (can_socketcan_batch) */
    /* recvmmsg's arguments, set up once at open, not at every call; opaque here, as
     * the socket types stay in can_socketcan.c */
    union can_socketcan_rx_msgs {
        unsigned char bytes[CAN_SOCKETCAN_RX_BATCH * CAN_SOCKETCAN_RX_SLOT_BYTES];
        void *align_ptr;
        uint64_t align_u64;
    } rx_msgs;
};

/**
 * Open a PF_CAN raw socket on channel, receiving only COMMAND and SENSOR of node_id.
 * On failure `detail` (if not NULL) gets one sentence, e.g. "no CAN interface 'vcan0'".
 * @retval 0 open; *can is ready
 * @retval FH_ERR_INVAL NULL argument, or channel name too long
 * @retval FH_ERR_RANGE node_id outside 1..15
 * @retval FH_ERR_NO_DEVICE the interface does not exist, or the kernel has no SocketCAN
 * @retval FH_ERR_IO socket, option or bind failure
 */
int can_socketcan_open(struct can_socketcan *sc, struct hal_can *can, const char *channel,
                       uint8_t node_id, char *detail, size_t detail_len);

/**
 * Take frames in batches (on) or one read per frame (off, the default). Batch while a
 * burst is expected, e.g. a segmented request arriving: in lockstep a wake-up brings one
 * frame, and recvmmsg makes a second, empty attempt for nothing (measured up to 14 %
 * slower lockstep in the test VM).
 */
void can_socketcan_batch(struct can_socketcan *sc, bool on);

void can_socketcan_close(struct can_socketcan *sc);

#endif
