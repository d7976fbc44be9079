/* The only file of the firmware that includes socket headers (see STYLE.md). */
#define _GNU_SOURCE
#include "can_socketcan.h"

#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include "fh_err.h"
#include "frames.h"
#include "forcehil_can.h"
#include "uds_ids.h"

/* A tick burst at 10 kHz must not overflow the queues while the process is descheduled. */
#define SOCK_BUF_BYTES (1 << 20)
#define SEND_RETRY_US 2000

/* The storage of struct can_socketcan's rx_msgs. recvmmsg writes each received entry's
 * msg_len and msg_hdr.msg_flags and msg_controllen (msg_namelen too if msg_name were
 * set); fill puts them back after reading, so that every call finds them as set up. */
struct rx_msgs {
    struct can_frame cf[CAN_SOCKETCAN_RX_BATCH];
    struct iovec iov[CAN_SOCKETCAN_RX_BATCH];
    struct mmsghdr msg[CAN_SOCKETCAN_RX_BATCH];
};
_Static_assert(sizeof(struct rx_msgs) <= sizeof(union can_socketcan_rx_msgs),
               "rx_msgs: raise CAN_SOCKETCAN_RX_SLOT_BYTES");
_Static_assert(_Alignof(struct rx_msgs) <= _Alignof(union can_socketcan_rx_msgs),
               "rx_msgs alignment");

static struct rx_msgs *rx_msgs(struct can_socketcan *sc)
{
    return (struct rx_msgs *)(void *)&sc->rx_msgs;
}

static void rx_msgs_init(struct can_socketcan *sc)
{
    struct rx_msgs *m = rx_msgs(sc);
    memset(m, 0, sizeof *m);
    for (unsigned i = 0; i < CAN_SOCKETCAN_RX_BATCH; i++) {
        m->iov[i].iov_base = &m->cf[i];
        m->iov[i].iov_len = sizeof m->cf[i];
        m->msg[i].msg_hdr.msg_iov = &m->iov[i];
        m->msg[i].msg_hdr.msg_iovlen = 1;
    }
}

static void put(char *detail, size_t len, const char *what, const char *channel, int err)
{
    if (detail != NULL && len > 0u) {
        (void)snprintf(detail, len, "%s '%s': %s", what, channel, strerror(err));
    }
}

static int sc_send(void *ctx, const struct fh_can_frame *frame)
{
    struct can_socketcan *sc = ctx;
    struct can_frame cf;
    memset(&cf, 0, sizeof cf);
    cf.can_id = frame->id & CAN_SFF_MASK;
    cf.can_dlc = frame->dlc;
    memcpy(cf.data, frame->data, frame->dlc);
    for (int waited_us = 0;; waited_us += 100) {
        const ssize_t n = write(sc->fd, &cf, sizeof cf);
        if (n == (ssize_t)sizeof cf) {
            return FH_OK;
        }
        if (n < 0 && errno == EINTR) {
            continue;
        }
        sc->last_errno = n < 0 ? errno : EIO;
        if (n < 0 && errno == ENOBUFS && waited_us < SEND_RETRY_US) {
            /* tx queue full: the interface drains it quickly; wait briefly, then drop */
            struct pollfd p = { .fd = sc->fd, .events = POLLOUT };
            (void)poll(&p, 1, 0);
            usleep(100);
            continue;
        }
        return (n < 0 && errno == ENOBUFS) ? FH_ERR_FULL : FH_ERR_IO;
    }
}

/* Wait up to timeout_us for one frame; batching, take every frame already queued behind
 * it too (MSG_WAITFORONE), up to CAN_SOCKETCAN_RX_BATCH, in the same syscall. */
static int fill(struct can_socketcan *sc, uint32_t timeout_us)
{
    if (timeout_us != sc->rx_timeout_us) {
        struct timeval tv = { .tv_sec = timeout_us / 1000000u,
                              .tv_usec = (suseconds_t)(timeout_us % 1000000u) };
        if (timeout_us == 0u) {
            tv.tv_usec = 1;   /* 0 would mean "block forever" */
        }
        if (setsockopt(sc->fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv) != 0) {
            sc->last_errno = errno;
            return FH_ERR_IO;
        }
        sc->rx_timeout_us = timeout_us;
    }
    struct rx_msgs *m = rx_msgs(sc);
    struct can_frame *cf = m->cf;
    sc->rx_next = 0u;
    sc->rx_count = 0u;
    int n;
    unsigned lens[CAN_SOCKETCAN_RX_BATCH];
    if (sc->batch) {
        /* it writes only the entries it returns (none on -1), put back below */
        n = recvmmsg(sc->fd, m->msg, CAN_SOCKETCAN_RX_BATCH, MSG_WAITFORONE, NULL);
        for (int i = 0; i < n; i++) {
            struct mmsghdr *h = &m->msg[i];
            lens[i] = h->msg_len;
            h->msg_len = 0u;
            h->msg_hdr.msg_flags = 0;
            h->msg_hdr.msg_controllen = 0u;
            h->msg_hdr.msg_namelen = 0u;
        }
    } else {
        const ssize_t got = read(sc->fd, &cf[0], sizeof cf[0]);
        n = got < 0 ? -1 : 1;
        lens[0] = got < 0 ? 0u : (unsigned)got;
    }
    if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) {
            return FH_ERR_TIMEOUT;   /* EINTR: let the caller look at its signal flag */
        }
        sc->last_errno = errno;
        return FH_ERR_IO;
    }
    if (n == 0) {
        return FH_ERR_TIMEOUT;
    }
    for (int i = 0; i < n; i++) {
        const struct can_frame *c = &cf[i];
        if (lens[i] != sizeof *c || (c->can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG))) {
            continue;   /* not a classic data frame: the filters should prevent it */
        }
        struct fh_can_frame *f = &sc->rx[sc->rx_count++];
        f->id = c->can_id & CAN_SFF_MASK;
        f->dlc = c->can_dlc;   /* as received: the drive counts a bad length as malformed */
        memcpy(f->data, c->data, c->can_dlc > FH_CAN_MAX_DLC ? FH_CAN_MAX_DLC : c->can_dlc);
    }
    return FH_OK;
}

static int sc_recv(void *ctx, struct fh_can_frame *frame, uint32_t timeout_us)
{
    struct can_socketcan *sc = ctx;
    if (sc->rx_next == sc->rx_count) {
        const int err = fill(sc, timeout_us);
        if (err != FH_OK) {
            return err;
        }
        if (sc->rx_count == 0u) {
            return FH_ERR_TIMEOUT;   /* only frames the filters should have kept out */
        }
    }
    *frame = sc->rx[sc->rx_next++];
    return FH_OK;
}

void can_socketcan_batch(struct can_socketcan *sc, bool on)
{
    sc->batch = on;
}

static const struct hal_can_ops sc_ops = { .send = sc_send, .recv = sc_recv };

int can_socketcan_open(struct can_socketcan *sc, struct hal_can *can, const char *channel,
                       uint8_t node_id, char *detail, size_t detail_len)
{
    if (sc == NULL || can == NULL || channel == NULL || strlen(channel) >= IFNAMSIZ) {
        if (detail != NULL && detail_len > 0u) {
            (void)snprintf(detail, detail_len, "invalid CAN channel name");
        }
        return FH_ERR_INVAL;
    }
    uint32_t cmd_id, sensor_id;
    if (frames_id(FRAMES_MSG_COMMAND, node_id, &cmd_id) != FH_OK ||
        frames_id(FRAMES_MSG_SENSOR, node_id, &sensor_id) != FH_OK) {
        return FH_ERR_RANGE;
    }
    sc->fd = -1;
    sc->rx_timeout_us = UINT32_MAX;
    sc->last_errno = 0;
    sc->rx_next = 0u;
    sc->rx_count = 0u;
    sc->batch = false;
    rx_msgs_init(sc);

    const int fd = socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
    if (fd < 0) {
        sc->last_errno = errno;
        put(detail, detail_len,
            errno == EAFNOSUPPORT ? "kernel has no SocketCAN (PF_CAN), cannot open"
                                  : "cannot open a CAN socket for", channel, errno);
        return (errno == EAFNOSUPPORT || errno == EPROTONOSUPPORT) ? FH_ERR_NO_DEVICE : FH_ERR_IO;
    }
    const unsigned ifindex = if_nametoindex(channel);
    if (ifindex == 0u) {
        sc->last_errno = errno;
        put(detail, detail_len, "no CAN interface", channel, errno);
        close(fd);
        return FH_ERR_NO_DEVICE;
    }
    /* Only this node's COMMAND, SENSOR and UDS_REQUEST, and the functional UDS request:
     * standard data frames, exact id. */
    const uint32_t uds_id = FORCEHIL_CAN_UDS_REQUEST_FRAME_ID - 1u + node_id;
    const struct can_filter filters[4] = {
        { .can_id = cmd_id, .can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG },
        { .can_id = sensor_id, .can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG },
        { .can_id = uds_id, .can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG },
        { .can_id = UDS_FUNCTIONAL_REQUEST, .can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG },
    };
    const int off = 0;
    const int buf = SOCK_BUF_BYTES;
    /* Loopback stays on (other sockets on this host, e.g. the plant, must see our
     * frames); receiving our own frames stays off. */
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters, sizeof filters) != 0 ||
        setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &off, sizeof off) != 0) {
        sc->last_errno = errno;
        put(detail, detail_len, "cannot set CAN filters on", channel, errno);
        close(fd);
        return FH_ERR_IO;
    }
    /* Best effort: FORCE needs privileges, the plain one is capped by rmem_max. */
    if (setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &buf, sizeof buf) != 0) {
        (void)setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &buf, sizeof buf);
    }
    if (setsockopt(fd, SOL_SOCKET, SO_SNDBUFFORCE, &buf, sizeof buf) != 0) {
        (void)setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &buf, sizeof buf);
    }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) != 0) {
        sc->last_errno = errno;
        put(detail, detail_len, "cannot bind to CAN interface", channel, errno);
        close(fd);
        return errno == ENODEV ? FH_ERR_NO_DEVICE : FH_ERR_IO;
    }
    sc->fd = fd;
    can->ops = &sc_ops;
    can->ctx = sc;
    return FH_OK;
}

void can_socketcan_close(struct can_socketcan *sc)
{
    if (sc != NULL && sc->fd >= 0) {
        close(sc->fd);
        sc->fd = -1;
    }
}
