#!/bin/sh
# Install what `python -m hil.vcan` needs for its VM mode (machines whose kernel has no
# CAN) and cache the VM's kernel and initramfs. Idempotent; run as root, e.g. from .ci/run:
#     sh hil/vcan/setup.sh && python -m hil.vcan check
set -eu
need=""
command -v qemu-system-x86_64 >/dev/null 2>&1 || need="$need qemu-system-x86"
[ -x /bin/busybox ] && ! ldd /bin/busybox >/dev/null 2>&1 || need="$need busybox-static"
if [ -n "$need" ] || [ "${FORCEHIL_APT_UPDATE:-0}" = 1 ]; then
    apt-get update -qq
fi
if [ -n "$need" ]; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $need
fi
# apt-get download (used by prepare) needs package lists: fetch them once if absent.
ls /var/lib/apt/lists/*_Packages >/dev/null 2>&1 || apt-get update -qq
PY="${PYTHON:-python3}"
cd "$(dirname "$0")/../.."
"$PY" -m hil.vcan prepare
