/* forcehil: a classic CAN frame as the firmware sees it, shared by proto/, app/ and ports. */
#ifndef FH_CAN_FRAME_H
#define FH_CAN_FRAME_H

#include <stdint.h>

#define FH_CAN_MAX_DLC 8u

struct fh_can_frame {
    uint32_t id;  /* 11-bit standard identifier */
    uint8_t dlc;  /* 0..8 */
    uint8_t data[FH_CAN_MAX_DLC];
};

#endif
