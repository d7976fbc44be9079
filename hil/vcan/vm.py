"""Run a command where vcan exists: inside a throwaway QEMU VM whose kernel has CAN.

The VM boots Debian's stock kernel (``linux-image-amd64``, CAN as modules) under TCG with
an initramfs built here (busybox-static + the modules). Its /init mounts the host's root
read-only over 9p, tmpfs on /tmp, /dev, /run, the requested writable directories over 9p
at the same paths as on the host, chroots into that tree, creates vcan0..vcanN-1 and runs
the command. The command's stdout and stderr come back through two virtio-serial ports
(the serial console, which carries the kernel's messages, is kept apart), its exit code
through a small writable 9p share of a per-run job directory.

Nothing is installed into the host's /boot: the kernel package is fetched with
``apt-get download`` and unpacked into a cache directory (``$FORCEHIL_VM_CACHE`` or
``~/.cache/forcehil/vm``) by :func:`prepare`.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import gzip
import hashlib
import io
import lzma
import os
import re
import secrets
import selectors
import shlex
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import BinaryIO

from hil.vcan.errors import VcanEnvironmentError

CACHE_ENV = "FORCEHIL_VM_CACHE"
DEBUG_ENV = "FORCEHIL_VM_DEBUG"
APPEND_ENV = "FORCEHIL_VM_APPEND"  # extra kernel command line arguments
KERNEL_METAPACKAGE = "linux-image-amd64"
APT_PACKAGES = ("qemu-system-x86", "busybox-static")
FORMAT_VERSION = "1"

# Modules to load, by module name; their dependencies (read from each module's .modinfo)
# are loaded first. Optional ones are skipped when the kernel lacks them.
REQUIRED_MODULES = (
    "virtio_pci",
    "virtio_console",
    "9pnet_virtio",
    "9p",
    "can",
    "can_raw",
    "can_dev",
    "vcan",
)
OPTIONAL_MODULES = ("can_bcm", "can_isotp", "can_gw", "virtio_rng")
# The driver of QEMU's emulated kvaser_pci (a Kvaser PCIcan-S, one SJA1000 channel): in
# the initramfs always, loaded only when a run asks for CAN controllers, so that a VM
# without them boots as before.
CAN_CONTROLLER_MODULES = ("kvaser_pci",)
CAN_CONTROLLER_DEVICE = "kvaser_pci"
DEFAULT_CAN_BITRATE = 1_000_000
MAX_CAN_CONTROLLERS = 8

_END = b"\x01FORCEHIL-END-"
_READY_MARK = b"FORCEHIL-READY"


# --------------------------------------------------------------------------- paths


def cache_dir() -> Path:
    """Where kernels and initramfs images are cached."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "forcehil" / "vm"


def _which_qemu() -> str | None:
    return shutil.which("qemu-system-x86_64")


def _is_static_elf(path: Path) -> bool:
    """True if ``path`` is an ELF executable without a program interpreter."""
    try:
        data = path.read_bytes()[:65536]
    except OSError:
        return False
    if data[:4] != b"\x7fELF" or data[4] != 2:  # 64-bit only
        return False
    order = "little" if data[5] == 1 else "big"
    phoff = int.from_bytes(data[0x20:0x28], order)
    phentsize = int.from_bytes(data[0x36:0x38], order)
    phnum = int.from_bytes(data[0x38:0x3A], order)
    for i in range(phnum):
        off = phoff + i * phentsize
        if int.from_bytes(data[off : off + 4], order) == 3:  # PT_INTERP
            return False
    return True


def _find_busybox() -> Path | None:
    candidates = [shutil.which("busybox"), "/bin/busybox", "/usr/bin/busybox"]
    for c in candidates:
        if c and _is_static_elf(Path(c)):
            return Path(c)
    return None


def missing_host_packages() -> list[str]:
    """Debian packages the VM mode needs that this machine lacks."""
    missing = []
    if _which_qemu() is None:
        missing.append("qemu-system-x86")
    if _find_busybox() is None:
        missing.append("busybox-static")
    if shutil.which("apt-get") is None or shutil.which("dpkg-deb") is None:
        missing.append("apt (apt-get and dpkg-deb)")
    return missing


def _install_hint(pkgs: Iterable[str]) -> str:
    return f"apt-get update && apt-get install -y {' '.join(pkgs)}"


# --------------------------------------------------------------------------- kernel


@dataclasses.dataclass(frozen=True)
class VmImage:
    """A kernel and an initramfs ready to boot."""

    kernel: Path
    initramfs: Path
    kernel_release: str


def _run(cmd: Sequence[str], cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(list(cmd), cwd=cwd, capture_output=True, text=True, check=False)


def _kernel_package_name() -> str:
    res = _run(["apt-cache", "depends", KERNEL_METAPACKAGE])
    if res.returncode == 0:
        for line in res.stdout.splitlines():
            m = re.match(r"\s*Depends:\s*(linux-image-\d\S*)", line)
            if m:
                return m.group(1)
    raise VcanEnvironmentError(
        f"apt does not know the package {KERNEL_METAPACKAGE} (its package lists are missing or "
        "stale): run 'apt-get update' once, then 'python -m hil.vcan prepare'"
    )


_KEEP_DIRS = (
    "kernel/drivers/virtio/",
    "kernel/drivers/char/virtio_console",
    "kernel/drivers/char/hw_random/",
    "kernel/net/9p/",
    "kernel/fs/9p/",
    "kernel/fs/netfs/",
    "kernel/fs/fscache/",
    "kernel/net/can/",
    "kernel/drivers/net/can/",
)


def _fetch_kernel(dest_root: Path) -> Path:
    """apt-get download + dpkg-deb -x the versioned kernel; keep vmlinuz and the modules we use."""
    pkg = _kernel_package_name()
    dest = dest_root / pkg
    if (dest / "ok").exists():
        return dest
    with tempfile.TemporaryDirectory(prefix="forcehil-kernel-", dir=dest_root) as tmp:
        tmpd = Path(tmp)
        res = _run(["apt-get", "download", pkg], cwd=tmpd)
        debs = list(tmpd.glob("*.deb"))
        if res.returncode != 0 or not debs:
            raise VcanEnvironmentError(
                f"'apt-get download {pkg}' failed: {res.stderr.strip()[-500:]}\n"
                "run 'apt-get update' once (and check that Debian's package archive is reachable)"
            )
        tree = tmpd / "x"
        res = _run(["dpkg-deb", "-x", str(debs[0]), str(tree)])
        if res.returncode != 0:
            raise VcanEnvironmentError(f"'dpkg-deb -x {debs[0].name}' failed: {res.stderr.strip()}")
        vmlinuz = sorted((tree / "boot").glob("vmlinuz-*"))
        moddirs = sorted((tree / "lib" / "modules").glob("*"))
        if not vmlinuz or not moddirs:
            raise VcanEnvironmentError(f"{debs[0].name} has no /boot/vmlinuz-* or /lib/modules/*")
        staging = tmpd / "out"
        (staging / "modules").mkdir(parents=True)
        shutil.copy2(vmlinuz[0], staging / "vmlinuz")
        moddir = moddirs[0]
        (staging / "release").write_text(moddir.name + "\n")
        builtin = moddir / "modules.builtin"
        if builtin.exists():
            shutil.copy2(builtin, staging / "modules.builtin")
        for ko in moddir.rglob("*.ko*"):
            rel = ko.relative_to(moddir).as_posix()
            if any(rel.startswith(k) for k in _KEEP_DIRS):
                target = staging / "modules" / rel
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(ko, target)
        (staging / "package").write_text(debs[0].name + "\n")
        (staging / "ok").write_text("ok\n")
        if dest.exists():
            shutil.rmtree(dest)
        staging.rename(dest)
    return dest


def _find_prepared_kernel(root: Path) -> Path | None:
    found = sorted(p.parent for p in root.glob("linux-image-*/ok"))
    return found[-1] if found else None


def _ko_bytes(path: Path) -> bytes:
    data = path.read_bytes()
    name = path.name
    if name.endswith(".ko.xz"):
        return lzma.decompress(data)
    if name.endswith(".ko.gz"):
        return gzip.decompress(data)
    if name.endswith(".ko.zst"):
        zstd = shutil.which("zstd")
        if zstd is None:
            raise VcanEnvironmentError(f"{name} is zstd-compressed: apt-get install -y zstd")
        return subprocess.run([zstd, "-dc", str(path)], capture_output=True, check=True).stdout
    return data


def _modname(s: str) -> str:
    return s.replace("-", "_")


def _modinfo(data: bytes, key: bytes) -> list[str]:
    out = []
    for m in re.finditer(rb"(?:^|\x00)" + re.escape(key) + rb"=([^\x00]*)", data):
        out.append(m.group(1).decode())
    return out


@dataclasses.dataclass
class _Module:
    name: str
    filename: str  # name inside the initramfs
    data: bytes
    depends: list[str]


def _resolve_modules(
    kdir: Path,
    required: Sequence[str] = REQUIRED_MODULES,
    optional: Sequence[str] = OPTIONAL_MODULES,
    loaded: Iterable[str] = (),
) -> list[_Module]:
    """The modules to insmod, dependencies first; those in ``loaded`` are left out."""
    index: dict[str, Path] = {}
    for ko in (kdir / "modules").rglob("*.ko*"):
        base = ko.name.split(".ko")[0]
        index[_modname(base)] = ko
    builtin: set[str] = set()
    if (kdir / "modules.builtin").exists():
        for line in (kdir / "modules.builtin").read_text().split():
            builtin.add(_modname(Path(line).name.split(".ko")[0]))
    order: list[_Module] = []
    seen: set[str] = set(loaded)

    def visit(name: str, required: bool, chain: tuple[str, ...]) -> None:
        if name in seen or name in builtin:
            return
        if name in chain:
            raise VcanEnvironmentError(f"module dependency cycle: {' -> '.join(chain)}")
        path = index.get(name)
        if path is None:
            if required:
                raise VcanEnvironmentError(
                    f"kernel module {name} is missing from {kdir.name}; delete {kdir} and "
                    "run 'python -m hil.vcan prepare' again"
                )
            return
        data = _ko_bytes(path)
        deps = [_modname(d) for dep in _modinfo(data, b"depends") for d in dep.split(",") if d]
        for d in deps:
            visit(d, True, (*chain, name))
        seen.add(name)
        order.append(_Module(name, f"{name}.ko", data, deps))

    for n in required:
        visit(n, True, ())
    for n in optional:
        visit(n, False, ())
    return order


# --------------------------------------------------------------------------- initramfs

INIT_SCRIPT = r"""#!/bin/busybox sh
# forcehil VM init: set up the guest, run one command, report its exit code, power off.
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
say() { echo "forcehil-init: $*" > /dev/console; }
die() {
    say "FAILED: $*"
    sync
    poweroff -f
    echo o > /proc/sysrq-trigger
    while :; do sleep 60; done
}
for m in $(cat /lib/modules/order); do
    insmod "/lib/modules/$m" || say "insmod $m failed"
done
O9P=trans=virtio,version=9p2000.L,msize=1048576
mount -t 9p -o "$O9P" fhjob /job || die "cannot mount the job share"
. /job/config.sh
R=/newroot
mount -t 9p -o "$O9P,cache=loose,ro" hostroot $R || die "cannot mount the host root"
[ -d $R/tmp ] && mount --bind $R/tmp /hosttmp
mount -t tmpfs -o mode=1777 tmpfs $R/tmp || die "tmpfs on /tmp"
mount -t proc proc $R/proc
mount -t sysfs sysfs $R/sys
mount -t devtmpfs devtmpfs $R/dev
mkdir -p $R/dev/pts $R/dev/shm
mount -t devpts devpts $R/dev/pts
mount -t tmpfs -o mode=1777 tmpfs $R/dev/shm
mount -t tmpfs -o mode=755 tmpfs $R/run
mkdir -p $R/run/forcehil
while read -r p; do
    [ -n "$p" ] || continue
    mkdir -p "$R$p" 2>/dev/null
    mount --bind "/hosttmp${p#/tmp}" "$R$p" || say "cannot show $p"
done < /job/readonly
while read -r tag p; do
    [ -n "$tag" ] || continue
    mkdir -p "$R$p" 2>/dev/null
    mount -t 9p -o "$O9P,$FH_WCACHE" "$tag" "$R$p" || die "cannot mount writable $p"
done < /job/writable
ip link set lo up
i=0
while [ $i -lt "$FH_NIF" ]; do
    ip link add dev vcan$i type vcan || die "cannot create vcan$i"
    echo 10000 > /sys/class/net/vcan$i/tx_queue_len
    ip link set vcan$i up || die "cannot bring up vcan$i"
    i=$((i + 1))
done
if [ "$FH_NCAN" -gt 0 ]; then
    for m in $(cat /lib/modules/order-can); do
        insmod "/lib/modules/$m" || die "insmod $m failed"
    done
    # busybox's ip cannot set a bitrate: the host's iproute2, from the chrooted tree
    IP=
    for p in /usr/sbin/ip /sbin/ip /usr/bin/ip /bin/ip; do
        [ -x "$R$p" ] && { IP=$p; break; }
    done
    [ -n "$IP" ] || die "the host has no iproute2 'ip' to set the CAN bitrate with"
    i=0
    while [ $i -lt "$FH_NCAN" ]; do
        n=0
        while [ ! -e /sys/class/net/can$i ] && [ $n -lt 50 ]; do sleep 0.1; n=$((n + 1)); done
        [ -e /sys/class/net/can$i ] || die "the emulated controller can$i did not appear"
        chroot $R $IP link set can$i type can bitrate "$FH_CANBR" \
            || die "cannot set can$i to $FH_CANBR bit/s"
        chroot $R $IP link set can$i up || die "cannot bring up can$i"
        i=$((i + 1))
    done
fi
OUT=; ERR=
for d in /sys/class/virtio-ports/*; do
    case "$(cat "$d/name" 2>/dev/null)" in
        fh.out) OUT=/dev/${d##*/} ;;
        fh.err) ERR=/dev/${d##*/} ;;
    esac
done
[ -n "$OUT" ] && [ -n "$ERR" ] || die "virtio-serial ports not found"
cp /job/run.sh $R/run/forcehil/run.sh
exec 3<>"$OUT" 4>"$ERR"
say "FORCEHIL-READY"
env -i chroot $R /bin/sh /run/forcehil/run.sh </dev/null >&3 2>&4 3>&- 4>&-
rc=$?
sync
echo $rc > /job/rc
sync
printf '\001FORCEHIL-END-%s\001' "$FH_NONCE" >&3
printf '\001FORCEHIL-END-%s\001' "$FH_NONCE" >&4
say "FORCEHIL-RC=$rc"
read -r -t 10 ack <&3
poweroff -f
echo o > /proc/sysrq-trigger
while :; do sleep 60; done
"""


def _cpio_newc(entries: list[tuple[str, int, bytes | str | None, int]]) -> bytes:
    """A cpio 'newc' archive. Entries: (name, mode, data or symlink target, rdev)."""
    out = io.BytesIO()
    for ino, (name, mode, data, rdev) in enumerate(entries, start=1):
        body = data.encode() if isinstance(data, str) else (data or b"")
        nb = name.encode() + b"\x00"
        hdr = "070701" + "".join(
            f"{v:08x}"
            for v in (
                ino,
                mode,
                0,
                0,
                1,
                0,
                len(body),
                0,
                0,
                os.major(rdev),
                os.minor(rdev),
                len(nb),
                0,
            )
        )
        out.write(hdr.encode() + nb)
        out.write(b"\x00" * (-(110 + len(nb)) % 4))
        out.write(body)
        out.write(b"\x00" * (-len(body) % 4))
    trailer = b"TRAILER!!!\x00"
    hdr = "070701" + "".join(f"{v:08x}" for v in (0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, len(trailer), 0))
    out.write(hdr.encode() + trailer)
    out.write(b"\x00" * (-(110 + len(trailer)) % 4))
    out.write(b"\x00" * (-out.tell() % 512))
    return out.getvalue()


def _build_initramfs(kdir: Path, busybox: Path) -> Path:
    modules = _resolve_modules(kdir)
    can_modules = _resolve_modules(kdir, CAN_CONTROLLER_MODULES, (), [m.name for m in modules])
    bb = busybox.read_bytes()
    h = hashlib.sha256()
    for part in (FORMAT_VERSION.encode(), INIT_SCRIPT.encode(), bb):
        h.update(hashlib.sha256(part).digest())
    for m in modules:
        h.update(m.name.encode() + hashlib.sha256(m.data).digest())
    h.update(b"can:")
    for m in can_modules:
        h.update(m.name.encode() + hashlib.sha256(m.data).digest())
    target = kdir / f"initramfs-{h.hexdigest()[:16]}.cpio.gz"
    if target.exists():
        return target
    d, f = stat.S_IFDIR | 0o755, stat.S_IFREG
    entries: list[tuple[str, int, bytes | str | None, int]] = [
        (name, d, None, 0)
        for name in (
            "bin",
            "dev",
            "proc",
            "sys",
            "job",
            "newroot",
            "hosttmp",
            "tmp",
            "lib",
            "lib/modules",
            "etc",
        )
    ]
    entries.append(("dev/console", stat.S_IFCHR | 0o600, None, os.makedev(5, 1)))
    entries.append(("dev/null", stat.S_IFCHR | 0o666, None, os.makedev(1, 3)))
    entries.append(("bin/busybox", f | 0o755, bb, 0))
    entries.append(("bin/sh", stat.S_IFLNK | 0o777, "busybox", 0))
    entries.append(("init", f | 0o755, INIT_SCRIPT, 0))
    order = "".join(m.filename + "\n" for m in modules)
    entries.append(("lib/modules/order", f | 0o644, order, 0))
    entries.append(("lib/modules/order-can", f | 0o644,
                    "".join(m.filename + "\n" for m in can_modules), 0))
    for m in (*modules, *can_modules):
        entries.append((f"lib/modules/{m.filename}", f | 0o644, m.data, 0))
    data = gzip.compress(_cpio_newc(entries), compresslevel=6)
    for old in kdir.glob("initramfs-*.cpio.gz"):
        with contextlib.suppress(OSError):
            old.unlink()
    tmp = target.with_name(f"{target.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    tmp.rename(target)
    return target


def prepare(*, fetch: bool = True) -> VmImage:
    """Make sure a kernel and an initramfs are cached; fetch the kernel with apt if needed.

    Raises VcanEnvironmentError saying what to install when something is missing.
    """
    missing = missing_host_packages()
    if missing:
        raise VcanEnvironmentError(
            "the vcan VM needs Debian packages that are missing: "
            f"{', '.join(missing)}; install them with: {_install_hint(APT_PACKAGES)}"
        )
    root = cache_dir()
    root.mkdir(parents=True, exist_ok=True)
    kdir = _find_prepared_kernel(root)
    if kdir is None:
        if not fetch:
            raise VcanEnvironmentError("no kernel prepared: run 'python -m hil.vcan prepare'")
        kdir = _fetch_kernel(root)
    busybox = _find_busybox()
    assert busybox is not None
    initramfs = _build_initramfs(kdir, busybox)
    kernel = _uncompressed_kernel(kdir) or kdir / "vmlinuz"
    return VmImage(kernel, initramfs, (kdir / "release").read_text().strip())


def _uncompressed_kernel(kdir: Path) -> Path | None:
    """The ELF vmlinux inside the bzImage, if it is xz-compressed and has a PVH entry.

    QEMU boots it directly through its PVH entry point: no BIOS real-mode setup and no
    decompression under TCG, which saves about 3 s of boot time.
    """
    target = kdir / "vmlinux"
    if target.exists():
        return target
    if (kdir / "no-vmlinux").exists():
        return None
    data = (kdir / "vmlinuz").read_bytes()
    i = data.find(b"\xfd7zXZ\x00")
    elf = b""
    if i >= 0:
        with contextlib.suppress(lzma.LZMAError):
            elf = lzma.LZMADecompressor(format=lzma.FORMAT_XZ).decompress(data[i:])
    if elf[:4] != b"\x7fELF" or b"Xen\x00" not in elf:  # the PVH ELF note is named "Xen"
        (kdir / "no-vmlinux").write_text("bzImage without an xz-compressed PVH vmlinux\n")
        return None
    tmp = target.with_name(f"vmlinux.{os.getpid()}.tmp")
    tmp.write_bytes(elf)
    tmp.rename(target)
    return target


# --------------------------------------------------------------------------- running


def check_can_controllers(n: int, bitrate: int) -> None:
    """VcanEnvironmentError naming the option when the controllers asked for cannot be had."""
    if not 0 <= n <= MAX_CAN_CONTROLLERS:
        raise VcanEnvironmentError(
            f"--can-controllers must lie in [0, {MAX_CAN_CONTROLLERS}], got {n}"
        )
    # an SJA1000 runs classic CAN up to 1 Mbit/s; the driver refuses what its clock cannot make
    if not 1 <= bitrate <= 1_000_000:
        raise VcanEnvironmentError(
            f"--can-bitrate must lie in [1, 1000000] bit/s (classic CAN), got {bitrate}"
        )


def _set_pdeathsig() -> None:
    """In the child: die with SIGKILL when the parent dies, so that no QEMU is left behind."""
    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def _dedupe_dirs(paths: Iterable[Path]) -> list[Path]:
    """Absolute, existing dirs; drop those inside another one; parents first."""
    res: list[Path] = []
    for p in sorted({Path(os.path.realpath(p)) for p in paths}, key=lambda q: len(q.parts)):
        if p == Path("/"):
            raise VcanEnvironmentError("the root directory cannot be shared writable")
        if not any(p.is_relative_to(q) for q in res):
            res.append(p)
    return res


def _check_path(p: Path) -> None:
    if any(c in str(p) for c in "\n\r\t ,\\") or not str(p).isprintable():
        raise VcanEnvironmentError(f"cannot share {str(p)!r}: no spaces, commas or backslashes")


@dataclasses.dataclass
class _Stream:
    fd: int
    sink: BinaryIO | None
    marker: bytes
    buf: bytes = b""
    done: bool = False

    def feed(self, chunk: bytes) -> None:
        if self.done:
            return
        self.buf += chunk
        i = self.buf.find(self.marker)
        if i >= 0:
            self._emit(self.buf[:i])
            self.buf = b""
            self.done = True
            return
        # Hold back only a tail that could be the start of the end marker.
        keep = 0
        for n in range(min(len(self.buf), len(self.marker) - 1), 0, -1):
            if self.marker.startswith(self.buf[-n:]):
                keep = n
                break
        if keep < len(self.buf):
            self._emit(self.buf[: len(self.buf) - keep])
            self.buf = self.buf[len(self.buf) - keep :]

    def flush_rest(self) -> None:
        if self.buf and not self.done:
            self._emit(self.buf)
        self.buf = b""

    def _emit(self, data: bytes) -> None:
        if not data or self.sink is None:
            return
        try:
            self.sink.write(data)
            self.sink.flush()
        except (BrokenPipeError, ValueError, OSError):
            self.sink = None


class _TermToExit:
    """While active (main thread only), SIGTERM/SIGHUP raise SystemExit so finally blocks run."""

    def __enter__(self) -> None:
        self.saved: dict[int, object] = {}
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGTERM, signal.SIGHUP):
            if signal.getsignal(sig) in (signal.SIG_DFL, None):
                self.saved[sig] = signal.signal(sig, self._handler)

    @staticmethod
    def _handler(signum: int, _frame: object) -> None:
        raise SystemExit(128 + signum)

    def __exit__(self, *exc: object) -> None:
        for sig, h in self.saved.items():
            signal.signal(sig, h)  # type: ignore[arg-type]


def _fifo_pair(base: Path) -> tuple[int, int]:
    """QEMU's 'pipe' chardev uses BASE.in (to the guest) and BASE.out (from the guest)."""
    os.mkfifo(f"{base}.in")
    os.mkfifo(f"{base}.out")
    fin = os.open(f"{base}.in", os.O_RDWR | os.O_NONBLOCK)
    fout = os.open(f"{base}.out", os.O_RDWR | os.O_NONBLOCK)
    return fin, fout


def _script(argv: Sequence[str], cwd: Path, env: dict[str, str]) -> str:
    lines = ["# generated by hil.vcan.vm", f"cd {shlex.quote(str(cwd))} || exit 125"]
    for k, v in env.items():
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", k):
            continue
        lines.append(f"export {k}={shlex.quote(v)}")
    lines.append("exec " + " ".join(shlex.quote(a) for a in argv))
    return "\n".join(lines) + "\n"


@dataclasses.dataclass
class RunStats:
    """Timings of the last run, for measurements."""

    boot_s: float | None = None
    total_s: float | None = None


last_run = RunStats()


def run_in_vm(
    argv: list[str],
    *,
    cwd: Path,
    writable: list[Path],
    env: dict[str, str],
    n_interfaces: int = 4,
    timeout_s: float | None = None,
    readonly: Sequence[Path] = (),
    stdout: BinaryIO | None = None,
    stderr: BinaryIO | None = None,
    memory_mib: int = 2048,
    cpus: int = 2,
    can_controllers: int = 0,
    can_bitrate: int = DEFAULT_CAN_BITRATE,
) -> int:
    """Run ``argv`` in a VM where vcan0..vcan{n_interfaces-1} exist; return its exit code.

    ``can_controllers``: that many emulated SJA1000 controllers (QEMU's kvaser_pci) on one
    emulated bus, driven by the guest kernel's own drivers, up as can0..can{N-1} at
    ``can_bitrate`` bit/s.

    The guest sees the host's root read-only, ``writable`` directories read-write at the
    same paths, a fresh tmpfs on /tmp (host paths below /tmp are hidden unless listed in
    ``writable`` or ``readonly``), and exactly the environment ``env``. Its stdin is
    /dev/null; its stdout and stderr are streamed to ``stdout``/``stderr`` (default: this
    process's). Raises VcanEnvironmentError if the VM cannot be started, fails, or runs
    longer than ``timeout_s`` (boot included).
    """
    if not argv:
        raise ValueError("argv is empty")
    check_can_controllers(can_controllers, can_bitrate)
    image = prepare(fetch=True)
    qemu = _which_qemu()
    assert qemu is not None
    cwd = Path(os.path.realpath(cwd))
    wdirs = _dedupe_dirs(writable)
    for p in wdirs:
        if not p.is_dir():
            raise VcanEnvironmentError(f"writable directory {p} does not exist")
    rdirs = [Path(os.path.realpath(p)) for p in readonly]
    rdirs = [p for p in rdirs if p.is_relative_to("/tmp")]
    rdirs = [p for p in rdirs if not any(p.is_relative_to(w) for w in wdirs)]
    for p in [cwd, *wdirs, *rdirs]:
        _check_path(p)
    out_sink = stdout if stdout is not None else sys.stdout.buffer
    err_sink = stderr if stderr is not None else sys.stderr.buffer
    debug = os.environ.get(DEBUG_ENV, "") not in ("", "0")
    nonce = secrets.token_hex(8)
    marker = _END + nonce.encode() + b"\x01"

    with contextlib.ExitStack() as stack:
        tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="forcehil-vm-")))
        job = tmp / "job"
        job.mkdir()
        (job / "config.sh").write_text(
            f"FH_NONCE={nonce}\nFH_NIF={int(n_interfaces)}\nFH_WCACHE=cache=loose\n"
            f"FH_NCAN={int(can_controllers)}\nFH_CANBR={int(can_bitrate)}\n"
        )
        (job / "writable").write_text("".join(f"w{i} {p}\n" for i, p in enumerate(wdirs)))
        (job / "readonly").write_text("".join(f"{p}\n" for p in rdirs))
        (job / "run.sh").write_text(_script(argv, cwd, env))
        fds: list[int] = []
        stack.callback(lambda: [os.close(fd) for fd in fds])
        con_in, con_out = _fifo_pair(tmp / "con")
        out_in, out_out = _fifo_pair(tmp / "out")
        err_in, err_out = _fifo_pair(tmp / "err")
        fds += [con_in, con_out, out_in, out_out, err_in, err_out]
        append = (
            "console=ttyS0 panic=-1 rdinit=/init "
            + ("loglevel=7" if debug else "quiet loglevel=0")
            + (" " + os.environ[APPEND_ENV] if os.environ.get(APPEND_ENV) else "")
        )
        cmd = [
            qemu,
            "-nodefaults",
            "-no-user-config",
            "-display",
            "none",
            "-no-reboot",
            "-machine",
            "pc",
            "-accel",
            "tcg,thread=multi",
            "-cpu",
            "max",
            "-smp",
            str(cpus),
            "-m",
            str(memory_mib),
            "-kernel",
            str(image.kernel),
            "-initrd",
            str(image.initramfs),
            "-append",
            append,
            "-chardev",
            f"pipe,id=con,path={tmp / 'con'}",
            "-serial",
            "chardev:con",
            "-device",
            "virtio-serial-pci,id=vs",
            "-chardev",
            f"pipe,id=out,path={tmp / 'out'}",
            "-device",
            "virtserialport,bus=vs.0,chardev=out,name=fh.out",
            "-chardev",
            f"pipe,id=err,path={tmp / 'err'}",
            "-device",
            "virtserialport,bus=vs.0,chardev=err,name=fh.err",
            "-virtfs",
            "local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap",
            "-virtfs",
            f"local,path={job},mount_tag=fhjob,security_model=none",
        ]
        for i, p in enumerate(wdirs):
            cmd += ["-virtfs", f"local,path={p},mount_tag=w{i},security_model=none,multidevs=remap"]
        if can_controllers:
            cmd += ["-object", "can-bus,id=canbus0"]
            for _ in range(can_controllers):
                cmd += ["-device", f"{CAN_CONTROLLER_DEVICE},canbus=canbus0"]
        qlog = open(tmp / "qemu.log", "w+b")  # closed by the stack
        stack.callback(qlog.close)
        stack.enter_context(_TermToExit())
        t0 = time.monotonic()
        proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=qlog,
            stderr=qlog,
            preexec_fn=_set_pdeathsig,
            start_new_session=True,
        )
        stack.callback(_reap, proc)
        streams = {
            out_out: _Stream(out_out, out_sink, marker),
            err_out: _Stream(err_out, err_sink, marker),
        }
        console = bytearray()
        boot_s: float | None = None
        sel = selectors.DefaultSelector()
        stack.callback(sel.close)
        for fd in (con_out, out_out, err_out):
            sel.register(fd, selectors.EVENT_READ)
        deadline = None if timeout_s is None else t0 + timeout_s
        acked_at: float | None = None

        def pump(fd: int) -> None:
            nonlocal boot_s
            while True:
                try:
                    chunk = os.read(fd, 1 << 16)
                except BlockingIOError:
                    return
                if not chunk:
                    return
                if fd == con_out:
                    console.extend(chunk)
                    if boot_s is None and _READY_MARK in console:
                        boot_s = time.monotonic() - t0
                    if debug:
                        with contextlib.suppress(OSError, ValueError):
                            sys.stderr.buffer.write(chunk)
                            sys.stderr.buffer.flush()
                    del console[:-65536]
                else:
                    streams[fd].feed(chunk)

        while True:
            now = time.monotonic()
            if deadline is not None and now > deadline:
                _reap(proc)
                stage = "it never finished booting" if boot_s is None else "the command ran on"
                raise VcanEnvironmentError(
                    f"the VM did not finish within {timeout_s:.0f} s (killed; {stage})"
                    + _tail(console)
                )
            wait = 0.5 if deadline is None else max(0.0, min(0.5, deadline - now))
            for key, _ in sel.select(wait):
                pump(key.fd)  # type: ignore[arg-type]
            if all(s.done for s in streams.values()) and acked_at is None:
                acked_at = time.monotonic()
                with contextlib.suppress(OSError):
                    os.write(out_in, b"ack\n")
            if proc.poll() is not None:
                for fd in (con_out, out_out, err_out):
                    pump(fd)
                break
            if acked_at is not None and time.monotonic() - acked_at > 10:
                break
        for s in streams.values():
            s.flush_rest()
        rc_file = job / "rc"
        last_run.boot_s = boot_s
        last_run.total_s = time.monotonic() - t0
        if rc_file.exists():
            text = rc_file.read_text().strip()
            if text.isdigit():
                return int(text)
        qlog.seek(0)
        qemu_msg = qlog.read().decode(errors="replace").strip()
        raise VcanEnvironmentError(
            "the VM stopped without reporting an exit code"
            + (f"; QEMU said: {qemu_msg[-2000:]}" if qemu_msg else "")
            + _tail(console)
        )
    raise AssertionError("unreachable")


def _tail(console: bytes | bytearray) -> str:
    text = bytes(console).decode(errors="replace").strip()
    if not text:
        return f" (no console output; set {DEBUG_ENV}=1 for the kernel's messages)"
    return "\n--- VM console (last lines) ---\n" + "\n".join(text.splitlines()[-40:])


def _reap(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(3)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
