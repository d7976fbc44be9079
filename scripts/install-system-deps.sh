#!/usr/bin/env bash
# Install the system packages forcehil needs, where they are missing (Debian/Ubuntu).
#   cmake gcc make       build the firmware and its tests
#   qemu-system-x86      the throwaway VM with vcan, for kernels without CAN
#   busybox-static       its initramfs
#   iproute2 procps      ip (vcan interfaces), pgrep (tests)
#   libsodium-dev        Ed25519/SHA-256 for the firmware's boot stage (Linux port)
#   gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm
#                        the Cortex-M4F port (make mcu) and its tests under QEMU (make test-mcu)
#   softhsm2             a PKCS#11 token for the test of `hil image sign --pkcs11-module`
#   chromium             the headless browser that opens report.html (tests/hil/test_report_browser.py)
# The VM's kernel package is fetched into a cache by `python -m hil.vcan prepare`.
set -euo pipefail
need=()
for pkg in cmake gcc make qemu-system-x86 busybox-static iproute2 procps libsodium-dev clang libclang-rt-14-dev cppcheck \
    gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm softhsm2 chromium; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need+=("$pkg")
done
[ ${#need[@]} -eq 0 ] && exit 0
if ! command -v apt-get >/dev/null; then
  echo "missing system packages: ${need[*]} (install them with your package manager)" >&2
  exit 1
fi
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
echo "installing system packages: ${need[*]}"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
