/*
 * forcehil-fw: the drive firmware as a Linux process on SocketCAN.
 *   forcehil-fw --channel vcan0 [--node-id N] [--params FILE] [--set name=value]...
 *               [--watchdog-timeout-ms MS] [--flash FILE]
 * Exit 0 on SIGINT/SIGTERM, 2 on a bad option, parameter or missing interface, 1 on a
 * CAN failure while running.
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "boot_stage.h"
#include "boot_uds.h"
#include "can_socketcan.h"
#include "clock_linux.h"
#include "crypto_sodium.h"
#include "drive.h"
#include "drive_uds_hooks.h"
#include "fh_err.h"
#include "forcehil_can.h"
#include "params.h"

#ifndef FW_VERSION_MAJOR
#define FW_VERSION_MAJOR 0
#define FW_VERSION_MINOR 0
#define FW_VERSION_PATCH 0
#endif

#define PROG "forcehil-fw"
#define EXIT_USAGE 2
#define RX_TIMEOUT_US 1000u
#define PARAM_FILE_MAX (64u * 1024u)
#define MAX_SETS 64

#if defined(FORCEHIL_PRODUCTION) && defined(FORCEHIL_TEST_HOOKS)
#error "a production build has no test hooks"
#endif
#if defined(FORCEHIL_TEST_HOOKS) && !defined(FORCEHIL_SECURITY_SECRET)
/* TEST builds only: the key of a drive never provisioned (hil provision replaces it) */
#define FORCEHIL_SECURITY_SECRET "forcehil-TEST-ONLY-security-secret"
#endif

static volatile sig_atomic_t g_stop;
static char **g_argv;   /* ECUReset re-runs the boot stage with the same arguments */

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

static void usage(FILE *out)
{
    fprintf(out,
            "usage: " PROG " --channel IFACE [--node-id N] [--params FILE]\n"
            "                   [--set name=value]... [--watchdog-timeout-ms MS]\n"
            "\n"
            "Drive firmware (DOB/RFOB sensorless force control) on a SocketCAN interface.\n"
            "\n"
            "  --channel IFACE           CAN interface, e.g. vcan0 (required)\n"
            "  --node-id N               node id 1..15 (default 1); ids are DBC id - 1 + N\n"
            "  --params FILE             parameter file: 'name = value' lines, '#' comments\n"
            "  --set name=value          override one parameter (after --params; repeatable)\n"
            "  --watchdog-timeout-ms MS  sensor timeout while ENABLED (default\n"
            "                            watchdog_ticks * period_s)\n"
            "  --flash FILE              file-backed flash with A/B image slots: boot the\n"
            "                            image it holds and accept updates over UDS\n"
            "  --version                 print the version and exit\n"
            "  --help                    print this help and exit\n"
            "\n"
            "Exit status: 0 on SIGINT/SIGTERM, 2 on a bad option, parameter or interface,\n"
            "1 on a CAN failure while running.\n");
}

static int fail(const char *fmt, const char *a, const char *b)
{
    fprintf(stderr, PROG ": ");
    fprintf(stderr, fmt, a, b);
    fputc('\n', stderr);
    return EXIT_USAGE;
}

static int parse_ulong(const char *text, unsigned long lo, unsigned long hi, unsigned long *out)
{
    char *end = NULL;
    errno = 0;
    if (text == NULL || text[0] == '\0' || text[0] == '-') {
        return FH_ERR_PARSE;
    }
    const unsigned long v = strtoul(text, &end, 10);
    if (errno != 0 || *end != '\0') {
        return FH_ERR_PARSE;
    }
    if (v < lo || v > hi) {
        return FH_ERR_RANGE;
    }
    *out = v;
    return FH_OK;
}

static int load_params_file(struct param_set *ps, const char *path)
{
    static char text[PARAM_FILE_MAX];
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        return fail("--params %s: %s", path, strerror(errno));
    }
    const size_t n = fread(text, 1, sizeof text, f);
    const int read_err = ferror(f);
    const int more = fgetc(f) != EOF;
    fclose(f);
    if (read_err) {
        return fail("--params %s: %s", path, "read error");
    }
    if (more) {
        return fail("--params %s: %s", path, "file larger than 64 KiB");
    }
    char msg[256];
    if (params_parse(ps, text, n, msg, sizeof msg, NULL) != FH_OK) {
        return fail("--params %s: %s", path, msg);
    }
    return 0;
}

static int apply_set(struct param_set *ps, const char *arg)
{
    char name[128];
    const char *eq = strchr(arg, '=');
    if (eq == NULL || eq == arg || (size_t)(eq - arg) >= sizeof name) {
        return fail("--set %s: %s", arg, "expected name=value");
    }
    memcpy(name, arg, (size_t)(eq - arg));
    name[eq - arg] = '\0';
    char msg[256];
    if (params_set_text(ps, name, eq + 1, msg, sizeof msg) != FH_OK) {
        return fail("--set %s: %s", arg, msg);
    }
    return 0;
}

static uint8_t app_make_seed(void *ctx, uint8_t seed[UDS_SEED_LEN])
{
    (void)ctx;
    crypto_sodium_seed(seed, UDS_SEED_LEN);   /* the kernel's random source */
    return UDS_NRC_OK;
}

#ifdef FORCEHIL_TEST_HOOKS
static uint8_t app_test_key(void *ctx, const uint8_t seed[UDS_SEED_LEN], uint8_t key[UDS_KEY_LEN])
{
    (void)ctx;
    static const char secret[] = FORCEHIL_SECURITY_SECRET;
    crypto_sodium_key((const uint8_t *)secret, sizeof secret - 1u, seed, UDS_SEED_LEN, key,
                      UDS_KEY_LEN);
    return UDS_NRC_OK;
}
#endif

static void app_reset(void *ctx, uint8_t type)
{
    (void)ctx;
    (void)type;   /* hard and soft reset both restart through the boot stage */
    boot_stage_reset(g_argv);
}

int main(int argc, char **argv)
{
    const char *channel = NULL;
    const char *params_path = NULL;
    const char *flash_path = NULL;
    g_argv = argv;
    unsigned long node_id = 1;
    unsigned long watchdog_ms = 0;
    const char *sets[MAX_SETS];
    int n_sets = 0;

    /* --set values are kept and applied after --params, whatever the order. */
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            return 0;
        }
        if (strcmp(a, "--version") == 0) {
            printf(PROG " %d.%d.%d\n", FW_VERSION_MAJOR, FW_VERSION_MINOR, FW_VERSION_PATCH);
            return 0;
        }
        const int takes_value = strcmp(a, "--channel") == 0 || strcmp(a, "--node-id") == 0 ||
                                strcmp(a, "--params") == 0 || strcmp(a, "--set") == 0 ||
                                strcmp(a, "--watchdog-timeout-ms") == 0 ||
                                strcmp(a, "--flash") == 0;
        if (!takes_value) {
            return fail("unknown option '%s'%s (see --help)", a, "");
        }
        if (i + 1 >= argc) {
            return fail("option %s needs a value%s", a, "");
        }
        const char *v = argv[++i];
        if (strcmp(a, "--channel") == 0) {
            channel = v;
        } else if (strcmp(a, "--node-id") == 0) {
            if (parse_ulong(v, 1, 15, &node_id) != FH_OK) {
                return fail("--node-id %s: %s", v, "expected a whole number 1..15");
            }
        } else if (strcmp(a, "--params") == 0) {
            params_path = v;
        } else if (strcmp(a, "--flash") == 0) {
            flash_path = v;
        } else if (strcmp(a, "--watchdog-timeout-ms") == 0) {
            if (parse_ulong(v, 1, 3600000ul, &watchdog_ms) != FH_OK) {
                return fail("--watchdog-timeout-ms %s: %s", v,
                            "expected a whole number of ms, 1..3600000");
            }
        } else {
            if (n_sets == MAX_SETS) {
                return fail("--set %s: %s", v, "too many --set options");
            }
            sets[n_sets++] = v;
        }
    }
    if (channel == NULL) {
        return fail("%s%s", "missing --channel (see --help)", "");
    }

    struct drive_config cfg;
    memset(&cfg, 0, sizeof cfg);
    params_defaults(&cfg.params);
    if (params_path != NULL && load_params_file(&cfg.params, params_path) != 0) {
        return EXIT_USAGE;
    }
    for (int i = 0; i < n_sets; i++) {
        if (apply_set(&cfg.params, sets[i]) != 0) {
            return EXIT_USAGE;
        }
    }
    struct core_config core_cfg;
    drive_core_config(&cfg.params, &core_cfg);
    const char *problem = core_config_problem(&core_cfg);
    if (problem != NULL) {
        return fail("parameters rejected: %s%s", problem, "");
    }
    cfg.node_id = (uint8_t)node_id;
    cfg.watchdog_timeout_ns = (uint64_t)watchdog_ms * 1000000u;
    cfg.fw_major = FW_VERSION_MAJOR;
    cfg.fw_minor = FW_VERSION_MINOR;
    cfg.fw_patch = FW_VERSION_PATCH;

    /* The boot stage: with a flash, this call execs the chosen image (same arguments)
     * and returns only in that image, or to run the built-in one. */
    static struct boot_stage bs;
    if (flash_path != NULL) {
        char why[192] = "";
        if (boot_stage_enter(&bs, flash_path, argv, why, sizeof why) != FH_OK) {
            return fail("--flash %s: %s", flash_path, why);
        }
    }

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;   /* no SA_RESTART: a blocked read returns at once */
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    struct can_socketcan sc;
    struct hal_can can;
    struct hal_clock clk;
    char detail[192];
    clock_linux_init(&clk);
    const int open_err = can_socketcan_open(&sc, &can, channel, (uint8_t)node_id, detail,
                                            sizeof detail);
    if (open_err != FH_OK) {
        return fail("--channel %s: %s", channel, detail);
    }

    static struct drive drive;
    int err = drive_init(&drive, &cfg, &can, &clk);
    if (err != FH_OK) {
        can_socketcan_close(&sc);
        return fail("drive init failed: %s%s", fh_err_str(err), "");
    }
    uint64_t now = 0;
    (void)hal_clock_now_ns(&clk, &now);
    static struct boot_uds bu;
    static struct uds_server uds;
    const struct boot_uds_app app = {
        .session_check = drive_hook_session_check, .read_did = drive_hook_read_did,
        .write_did = drive_hook_write_did, .make_seed = app_make_seed,
#ifdef FORCEHIL_TEST_HOOKS
        .compute_key = app_test_key,
#endif
        .reset = app_reset, .ctx = &drive,
    };
    boot_uds_init(&bu, flash_path != NULL ? &bs.boot : NULL, &app,
                  flash_path != NULL ? bs.slot : BOOT_SLOT_NONE, flash_path != NULL && bs.trial,
                  FW_VERSION_MAJOR, FW_VERSION_MINOR, FW_VERSION_PATCH);
    const struct isotp_config link = {
        .rx_id = FORCEHIL_CAN_UDS_REQUEST_FRAME_ID - 1u + (uint32_t)node_id,
        .tx_id = FORCEHIL_CAN_UDS_RESPONSE_FRAME_ID - 1u + (uint32_t)node_id,
        /* BS 0, STmin 0: a tester sends a whole TransferData block (1171 CFs) at the bus's
         * speed without waiting for us. Nothing is lost: the socket's receive buffer
         * (SOCK_BUF_BYTES) holds several blocks, and a CF costs one copy per loop pass,
         * so the watchdog and the control tick are still served between frames. */
        .padding = UDS_PADDING, .block_size = 0u, .st_min = 0u,
    };
    if (uds_server_init(&uds, &link, &can, &boot_uds_ops, &bu, now) == FH_OK) {
        drive_attach_uds(&drive, &uds);
    }
    (void)drive_start(&drive, now);   /* if refused, the 100 ms heartbeat sends the next */
    if (flash_path != NULL && bs.trial) {
        /* Self-test passed (parameters, CAN, control core up): keep this image. The
         * test hook below (test builds only) stands for an image that dies before. */
#ifdef FORCEHIL_TEST_HOOKS
        const char *fail_env = getenv("FORCEHIL_TEST_FAIL_SELFTEST");
        if (fail_env != NULL && fail_env[0] == '1') {
            fprintf(stderr, PROG ": self-test failed (FORCEHIL_TEST_FAIL_SELFTEST)\n");
            can_socketcan_close(&sc);
            return 3;
        }
#endif
        bu.running_on_trial = boot_stage_confirm(&bs) != FH_OK;
    }

    int rc = 0;
    (void)hal_clock_now_ns(&clk, &now);
    while (!g_stop) {
        struct fh_can_frame f;
        /* Wake at the watchdog's deadline: the fault (and its zero current) is due then.
         * now is the time of the last read from the socket: one clock read per batch, not
         * two per frame (the clock is an emulated HPET read in the test VM); the frames
         * of one batch were queued together. */
        const uint64_t due_us = drive_poll_due_ns(&drive, now) / 1000u;
        const bool from_socket = sc.rx_next == sc.rx_count;
        /* a segmented request's consecutive frames come in a burst: batch them then */
        can_socketcan_batch(&sc, uds.link.rx_state == ISOTP_RX_BUSY);
        err = hal_can_recv(&can, &f, due_us < RX_TIMEOUT_US ? (uint32_t)due_us : RX_TIMEOUT_US);
        if (from_socket) {
            (void)hal_clock_now_ns(&clk, &now);
        }
        if (err == FH_OK) {
            (void)drive_on_frame(&drive, f.id, f.data, f.dlc, now);
        } else if (err != FH_ERR_TIMEOUT) {
            fprintf(stderr, PROG ": CAN receive on %s failed: %s\n", channel,
                    strerror(sc.last_errno));
            rc = 1;
            break;
        }
        (void)drive_poll(&drive, now);
    }
    can_socketcan_close(&sc);
    return rc;
}
