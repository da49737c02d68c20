"""Run commands against real SocketCAN inside a QEMU guest.

The host kernel may have no CAN support at all (``socket(AF_CAN)`` fails with errno 97).
This harness boots a stock Debian kernel under QEMU with software emulation (TCG), with the
host's root filesystem shared read-only over 9p, so the guest runs the host's own Python,
venv, project and ``candump``. A second, writable 9p share (mounted at ``/run/out`` in the
guest) brings results back. In the guest a wrapper script creates ``vcan0``, records every
frame with ``candump -L -r 8388608 vcan0 > /run/out/candump.log``, runs the payload, writes
the payload's exit status to ``/run/out/exit_status`` and powers the guest off.

Everything comes from Debian packages: ``qemu-system-x86`` (``--no-install-recommends``),
``busybox-static``, ``cpio``, ``can-utils``, ``iproute2`` and a ``linux-image-*-amd64``
package fetched with ``apt-get download`` on first use (cached per machine).

Exceptions::

    GuestError
     +-- GuestUnavailable   QEMU or an ingredient is missing here: callers should skip
     +-- GuestRunError      the guest ran but the payload failed or never reported

Timings on the development machine (docs/socketcan-guest.md): boot to the wrapper 3.7 to
5.6 s when the host is quiet (much more under load), CPU-bound Python about 20 times slower
than on the host, imports read over 9p slower still.
"""

from __future__ import annotations

import dataclasses
import fcntl
import gzip
import hashlib
import json
import lzma
import math
import os
import re
import shlex
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

__all__ = [
    "GuestError",
    "GuestImage",
    "GuestResult",
    "GuestRunError",
    "GuestUnavailable",
    "REPO_ROOT",
    "default_cache_dir",
    "ensure_guest_image",
    "project_command",
    "qemu_available",
    "run_in_guest",
    "run_project_command_in_guest",
]

#: The repository this harness belongs to (``tests/guest/`` is two levels below it).
REPO_ROOT = Path(__file__).resolve().parents[2]

def _qemu() -> str:
    """The QEMU binary: ``$SUSPENSION_HIL_QEMU`` or ``qemu-system-x86_64``."""
    return os.environ.get("SUSPENSION_HIL_QEMU") or "qemu-system-x86_64"


#: Bumped whenever the initramfs recipe changes, so cached images are rebuilt.
RECIPE_VERSION = 2
#: Modules to load in the initramfs; their dependencies are found from each ``.modinfo``.
ROOT_MODULES = ("virtio_pci", "9pnet_virtio", "9p", "can-raw", "can-bcm", "vcan")
BUSYBOX_APPLETS = ("sh", "mount", "insmod", "switch_root", "sed", "mkdir", "cat", "echo",
                   "sleep", "ls", "poweroff")
START_MARK = "@@GUEST-WRAPPER-START@@"
END_MARK = "@@GUEST-WRAPPER-END@@"
GUEST_PATH = "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin"
MSIZE = 262144
#: Host environment variables the guest inherits (caches built on the host stay visible).
PASS_ENV = ("HOME", "XDG_CACHE_HOME", "SUSPENSION_HIL_FMU_DIR", "LANG", "LC_ALL")


class GuestError(Exception):
    """Base class of every error raised by this harness."""


class GuestUnavailable(GuestError):
    """QEMU, a Debian package or the kernel download is not available on this machine."""


class GuestRunError(GuestError):
    """The guest booted but the payload failed, timed out or never wrote its status."""


@dataclasses.dataclass(frozen=True)
class GuestImage:
    """A bootable kernel and initramfs, built once per machine and cached."""

    kernel: Path
    initrd: Path
    kernel_version: str
    modules: tuple[str, ...]
    #: Seconds spent building it in this process (0.0 when taken from the cache).
    build_s: float = 0.0


@dataclasses.dataclass
class GuestResult:
    """What one guest run left behind."""

    out_dir: Path
    console: str
    #: The payload's exit status as written by the guest; ``None`` if it never got there.
    exit_status: int | None
    qemu_returncode: int
    timed_out: bool
    #: Host wall time from QEMU start to QEMU exit [s].
    wall_s: float
    #: Host wall time from QEMU start to the wrapper's first console line [s].
    boot_s: float | None
    #: Guest ``/proc/uptime`` when the wrapper started [s].
    guest_uptime_at_start_s: float | None
    #: Why the wrapper could not prepare the guest (mount, vcan0, candump), if it could not.
    setup_error: str | None

    @property
    def candump_log(self) -> Path:
        """The ``candump -L vcan0`` log written in the guest."""
        return self.out_dir / "candump.log"

    def candump_frames(self) -> list:
        """candump's frames (``can.Message``) in wire order.

        candump writes frames in the order they reach its socket; on an SMP guest an answer
        can overtake the request it answers (seen on vcan0 with ``-smp 2``). The kernel's
        timestamps are taken before that, so sorting by them restores the wire order.
        """
        import can  # python-can, only needed on the host when reading a trace

        return sorted(can.LogReader(self.candump_log), key=lambda m: m.timestamp)

    def background_status(self, i: int) -> int | None:
        """Exit status of background command ``i`` of :func:`run_project_command_in_guest`."""
        value = _read_float(self.out_dir / f"bg{i}.status")
        return None if value is None else int(value)

    def command_s(self) -> float | None:
        """Guest time [s] the foreground command of :func:`run_project_command_in_guest` took."""
        try:
            start, end = (float(x) for x in (self.out_dir / "cmd_uptime").read_text().split())
        except (OSError, ValueError):
            return None
        return end - start

    def check(self) -> GuestResult:
        """Return self if the payload exited 0, else raise :class:`GuestRunError`."""
        if self.exit_status == 0:
            return self
        if self.timed_out:
            why = "QEMU timed out"
        elif self.setup_error:
            why = f"guest setup failed: {self.setup_error}"
        elif self.exit_status is None:
            why = f"the guest never reported an exit status (QEMU rc {self.qemu_returncode})"
        else:
            why = f"payload exit status {self.exit_status}"
        tail = "\n".join(self.console.splitlines()[-40:])
        raise GuestRunError(f"{why}; console tail:\n{tail}")


# ---------------------------------------------------------------------------------------
# availability


def _which(name: str) -> str | None:
    return shutil.which(name, path=os.environ.get("PATH", "") + os.pathsep + GUEST_PATH)


def _elf_is_static(path: Path) -> bool:
    """True when the ELF file has no program interpreter (PT_INTERP), i.e. is static."""
    with path.open("rb") as f:
        head = f.read(64)
        if head[:4] != b"\x7fELF" or head[4] != 2:
            return False
        phoff, = struct.unpack_from("<Q", head, 0x20)
        phentsize, phnum = struct.unpack_from("<HH", head, 0x36)
        f.seek(phoff)
        table = f.read(phentsize * phnum)
    return all(struct.unpack_from("<I", table, i * phentsize)[0] != 3 for i in range(phnum))


def _find_busybox() -> Path | None:
    for cand in ("/bin/busybox", "/usr/bin/busybox"):
        p = Path(cand)
        if p.is_file() and _elf_is_static(p):
            return p
    return None


def qemu_available() -> tuple[bool, str]:
    """Whether a guest can be built and booted here, and if not, why (one line)."""
    missing = []
    for tool, pkg in ((_qemu(), "qemu-system-x86"), ("timeout", "coreutils"),
                      ("candump", "can-utils"), ("ip", "iproute2"), ("cpio", "cpio")):
        if _which(tool) is None:
            missing.append(f"{tool} (Debian package {pkg})")
    if _find_busybox() is None:
        missing.append("a static busybox (Debian package busybox-static)")
    if missing:
        return False, "missing " + ", ".join(missing)
    if os.uname().machine != "x86_64":
        return False, f"the guest recipe is for x86_64 hosts, not {os.uname().machine}"
    cached = _cached_images(default_cache_dir())
    if not cached and not os.environ.get("SUSPENSION_HIL_GUEST_KERNEL_DEB"):
        for tool in ("apt-get", "apt-cache", "dpkg"):
            if _which(tool) is None:
                return False, f"no cached guest kernel and no {tool} to fetch one"
    return True, f"{_qemu()} at {_which(_qemu())}"


# ---------------------------------------------------------------------------------------
# image


def default_cache_dir() -> Path:
    """``${XDG_CACHE_HOME:-~/.cache}/suspension-hil/guest``."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "suspension-hil" / "guest"


def _init_script() -> str:
    """The initramfs ``/init`` (busybox sh): modules, host root over 9p, switch_root."""
    return f"""#!/bin/sh
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
for m in $(cat /modules.order); do
  insmod /lib/modules/$m.ko || echo "guest-init: insmod $m failed"
done
CMD=""
for w in $(cat /proc/cmdline); do
  case "$w" in guestcmd=*) CMD="${{w#guestcmd=}}";; esac
done
if [ -z "$CMD" ]; then echo "guest-init: no guestcmd= on the kernel command line"; poweroff -f; fi
if ! mount -t 9p -o ro,trans=virtio,version=9p2000.L,msize={MSIZE},cache=loose \\
    hostroot /newroot; then
  echo "guest-init: cannot mount the host root"; poweroff -f
fi
mount -o move /proc /newroot/proc
mount -o move /sys /newroot/sys
mount -o move /dev /newroot/dev
exec switch_root /newroot /bin/sh "$CMD"
"""


def _recipe_digest() -> str:
    text = json.dumps([RECIPE_VERSION, ROOT_MODULES, BUSYBOX_APPLETS, _init_script()])
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _cached_images(cache_dir: Path) -> list[Path]:
    return sorted(cache_dir.glob(f"*-{_recipe_digest()}/manifest.json"))


def _run(cmd: Sequence[str], cwd: Path | None = None, what: str = "") -> str:
    try:
        proc = subprocess.run(list(cmd), cwd=cwd, capture_output=True, text=True, timeout=600)
    except FileNotFoundError as exc:
        raise GuestUnavailable(f"{cmd[0]} not found ({what})") from exc
    if proc.returncode != 0:
        raise GuestUnavailable(f"{' '.join(cmd)} failed ({what}): {proc.stderr.strip()[-400:]}")
    return proc.stdout


def _kernel_package() -> str:
    out = _run(["apt-cache", "depends", "linux-image-amd64"], what="find the kernel package")
    names = re.findall(r"Depends:\s*(linux-image-[0-9][\w.+-]*-amd64)\b", out)
    if not names:
        raise GuestUnavailable(f"apt-cache depends linux-image-amd64 names no kernel: {out!r}")
    return names[0]


def _modinfo_depends(ko: Path) -> list[str]:
    """The ``depends=`` list from a kernel module's ``.modinfo`` ELF section."""
    data = ko.read_bytes()
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x3A)

    def section(i: int) -> tuple[int, bytes]:
        name, _type, _flags, _addr, off, size = struct.unpack_from(
            "<IIQQQQ", data, shoff + i * shentsize)
        return name, data[off:off + size]

    _, names = section(shstrndx)
    for i in range(shnum):
        name_off, body = section(i)
        if names[name_off:names.index(b"\0", name_off)] == b".modinfo":
            for entry in body.split(b"\0"):
                if entry.startswith(b"depends="):
                    return [d for d in entry[8:].decode().split(",") if d]
            return []
    raise GuestError(f"{ko} has no .modinfo section")


def _module_order(mod_root: Path, roots: Sequence[str]) -> list[Path]:
    """Module files in load order (dependencies first); built-in modules are skipped."""
    by_name = {p.name[:-3]: p for p in mod_root.rglob("*.ko")}
    builtin_file = mod_root / "modules.builtin"
    builtin = set()
    if builtin_file.exists():
        builtin = {Path(line).name.removesuffix(".ko")
                   for line in builtin_file.read_text().split()}
    order: list[Path] = []
    seen: set[str] = set()

    def visit(name: str) -> None:
        if name in seen:
            return
        seen.add(name)
        alt = name.replace("_", "-") if name not in by_name else name
        alt = alt if alt in by_name else name.replace("-", "_")
        if alt not in by_name:
            if name in builtin or alt in builtin:
                return
            raise GuestError(f"kernel module {name} not found in {mod_root}")
        for dep in _modinfo_depends(by_name[alt]):
            visit(dep)
        order.append(by_name[alt])

    for root in roots:
        visit(root)
    return order


def _build_initramfs(tree: Path, modules: Sequence[Path], busybox: Path, out: Path) -> None:
    for d in ("bin", "proc", "sys", "dev", "newroot", "lib/modules"):
        (tree / d).mkdir(parents=True, exist_ok=True)
    shutil.copy2(busybox, tree / "bin" / "busybox")
    for applet in BUSYBOX_APPLETS:
        (tree / "bin" / applet).symlink_to("busybox")
    for ko in modules:
        shutil.copy2(ko, tree / "lib" / "modules" / ko.name)
    (tree / "modules.order").write_text("".join(f"{ko.name[:-3]}\n" for ko in modules))
    init = tree / "init"
    init.write_text(_init_script())
    init.chmod(0o755)
    names = sorted(str(p.relative_to(tree)) for p in tree.rglob("*"))
    archive = subprocess.run(["cpio", "-o", "-H", "newc", "--quiet"], cwd=tree,
                             input=("\n".join(["."] + names) + "\n").encode(),
                             capture_output=True, check=True).stdout
    with gzip.open(out, "wb", compresslevel=6) as f:
        f.write(archive)


def _has_pvh_note(elf: bytes) -> bool:
    """True when an ELF64 image has a ``Xen`` note of type 18 (XEN_ELFNOTE_PHYS32_ENTRY)."""
    if elf[:5] != b"\x7fELF\x02":
        return False
    phoff, = struct.unpack_from("<Q", elf, 0x20)
    phentsize, phnum = struct.unpack_from("<HH", elf, 0x36)
    for i in range(phnum):
        p_type, _flags, off, _va, _pa, size = struct.unpack_from(
            "<IIQQQQ", elf, phoff + i * phentsize)
        pos, end = off, off + size
        while p_type == 4 and pos + 12 <= end:  # PT_NOTE
            namesz, descsz, n_type = struct.unpack_from("<III", elf, pos)
            name = elf[pos + 12:pos + 12 + namesz].rstrip(b"\0")
            if name == b"Xen" and n_type == 18:
                return True
            pos += 12 + (namesz + 3) // 4 * 4 + (descsz + 3) // 4 * 4
    return False


def _extract_elf_kernel(bzimage: Path, out: Path) -> bool:
    """Unpack the ELF ``vmlinux`` from an xz-compressed bzImage; False if it is not one.

    QEMU boots an ELF kernel with a PVH note directly (Debian sets ``CONFIG_PVH=y``), which
    skips the kernel's self-decompression: about 3 s less per boot under TCG.
    """
    data = bzimage.read_bytes()
    start = data.find(b"\xfd7zXZ\x00")
    if start < 0:
        return False
    try:
        elf = lzma.LZMADecompressor(format=lzma.FORMAT_XZ).decompress(data[start:])
    except lzma.LZMAError:
        return False
    if not _has_pvh_note(elf):
        return False
    out.write_bytes(elf)
    return True


def _image_from_manifest(manifest: Path, build_s: float = 0.0) -> GuestImage:
    info = json.loads(manifest.read_text())
    folder = manifest.parent
    return GuestImage(kernel=folder / "vmlinuz", initrd=folder / "initrd.gz",
                      kernel_version=info["kernel_version"], modules=tuple(info["modules"]),
                      build_s=build_s)


def ensure_guest_image(cache_dir: Path | None = None) -> GuestImage:
    """Return the cached kernel + initramfs, building them first if needed.

    The kernel is the ``linux-image-6.1.0-NN-amd64`` package that ``apt-cache depends
    linux-image-amd64`` names (or the ``.deb`` in ``$SUSPENSION_HIL_GUEST_KERNEL_DEB``),
    fetched with ``apt-get download`` and unpacked with ``dpkg -x``. Concurrent callers are
    serialised with a lock file; a cached image is reused without asking apt again.
    """
    cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    cache_dir.mkdir(parents=True, exist_ok=True)
    with (cache_dir / ".lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        cached = _cached_images(cache_dir)
        if cached:
            return _image_from_manifest(cached[-1])
        ok, why = qemu_available()
        if not ok:
            raise GuestUnavailable(why)
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory(dir=cache_dir, prefix="build-") as tmp:
            work = Path(tmp)
            deb_env = os.environ.get("SUSPENSION_HIL_GUEST_KERNEL_DEB")
            if deb_env:
                deb = Path(deb_env)
            else:
                pkg = _kernel_package()
                _run(["apt-get", "download", pkg], cwd=work, what="fetch the guest kernel")
                debs = sorted(work.glob(f"{pkg}_*.deb"))
                if not debs:
                    raise GuestUnavailable(f"apt-get download {pkg} left no .deb")
                deb = debs[0]
            _run(["dpkg", "-x", str(deb), str(work / "pkg")], what="unpack the guest kernel")
            vmlinuz = sorted((work / "pkg" / "boot").glob("vmlinuz-*"))
            mod_roots = sorted((work / "pkg" / "lib" / "modules").glob("*"))
            if not vmlinuz or not mod_roots:
                raise GuestError(f"{deb.name} holds no boot/vmlinuz-* or lib/modules/*")
            kver = mod_roots[0].name
            modules = _module_order(mod_roots[0], ROOT_MODULES)
            busybox = _find_busybox()
            assert busybox is not None  # checked by qemu_available()
            final = cache_dir / f"{kver}-{_recipe_digest()}"
            staging = work / "image"
            staging.mkdir()
            elf = _extract_elf_kernel(vmlinuz[0], staging / "vmlinuz")
            if not elf:
                shutil.copy2(vmlinuz[0], staging / "vmlinuz")
            _build_initramfs(work / "initramfs", modules, busybox, staging / "initrd.gz")
            names = [ko.name[:-3] for ko in modules]
            (staging / "manifest.json").write_text(json.dumps(
                {"kernel_version": kver, "deb": deb.name, "modules": names, "pvh_elf": elf,
                 "recipe": RECIPE_VERSION}, indent=1))
            if final.exists():
                shutil.rmtree(final)
            staging.rename(final)
        for old in cache_dir.glob("*/manifest.json"):
            if old.parent != final:  # an image of an older recipe or kernel
                shutil.rmtree(old.parent, ignore_errors=True)
        return _image_from_manifest(final / "manifest.json", time.perf_counter() - t0)


# ---------------------------------------------------------------------------------------
# running


def _wrapper_script(env: Mapping[str, str]) -> str:
    """The guest's first process after switch_root: prepare, run payload.sh, power off."""
    exports = "".join(f"  export {k}={shlex.quote(v)}\n" for k, v in env.items())
    return f"""#!/bin/sh
export PATH={GUEST_PATH}
echo "{START_MARK} $(cat /proc/uptime)"
fail() {{ echo "$*" > /run/out/setup_error 2>/dev/null; echo "guest-wrapper: $*"; }}
mount -t tmpfs -o mode=0755 tmpfs /run
mkdir -p /run/out /run/tmp /dev/shm
mount -t tmpfs -o mode=1777 tmpfs /dev/shm
if mount -t 9p -o trans=virtio,version=9p2000.L,msize={MSIZE} outdir /run/out; then
  cut -d' ' -f1 /proc/uptime > /run/out/uptime_at_start
  export TMPDIR=/run/tmp PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1
  export MPLBACKEND=Agg MPLCONFIGDIR=/run/tmp/matplotlib
{exports}  if ip link add dev vcan0 type vcan && ip link set vcan0 mtu 72 \\
      && ip link set up vcan0; then
    # a large receive buffer: candump writes through 9p, and when a write stalls it, a
    # full socket queue would drop frames (the wire's witness must hold every one)
    candump -L -r 8388608 vcan0 > /run/out/candump.log 2> /run/out/candump.err &
    CANDUMP=$!
    i=0
    while ! grep -q vcan0 /proc/net/can/rcvlist_all 2>/dev/null && [ $i -lt 500 ]; do
      sleep 0.01; i=$((i + 1))
    done
    if kill -0 $CANDUMP 2>/dev/null; then
      cd /run/out
      ( /bin/sh /run/out/payload.sh; echo $? > /run/out/exit_status ) 2>&1 \\
        | tee /run/out/console.log
      kill -INT $CANDUMP
      wait $CANDUMP
      echo $? > /run/out/candump_status
    else
      fail "candump did not start: $(cat /run/out/candump.err)"
    fi
  else
    fail "cannot create vcan0"
  fi
  cd /
  sync
  umount /run/out
else
  echo "guest-wrapper: cannot mount the outdir share"
fi
echo "{END_MARK}"
echo o > /proc/sysrq-trigger
while true; do :; done
"""


def _read_float(path: Path) -> float | None:
    try:
        return float(path.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def run_in_guest(script: str, out_dir: Path, timeout_s: float = 60.0, *,
                 image: GuestImage | None = None, memory_mb: int = 1024, smp: int = 2,
                 cpu: str = "max", accel: str = "tcg",
                 env: Mapping[str, str] | None = None) -> GuestResult:
    """Boot the guest, run the POSIX sh ``script`` in it, return what came back.

    ``out_dir`` (host) is mounted at ``/run/out`` in the guest and is the payload's working
    directory; it receives ``payload.sh``, ``candump.log`` (``candump -L vcan0`` for the
    whole payload), ``console.log`` and ``exit_status``. The guest sees the host's root
    read-only at ``/`` with a tmpfs on ``/run`` (``TMPDIR=/run/tmp``); ``vcan0`` is up,
    with the MTU of CAN FD (72), so it carries classic and CAN FD frames.
    The host's ``HOME``, ``XDG_CACHE_HOME``, ``SUSPENSION_HIL_FMU_DIR`` and locale pass
    through (so caches built on the host, such as the FMUs, are found; they are read-only),
    then ``env``.
    ``timeout_s`` bounds the whole QEMU run [s].
    """
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in ("exit_status", "setup_error", "candump.log", "candump_status",
                  "uptime_at_start", "console.log", "cmd_uptime"):
        (out_dir / stale).unlink(missing_ok=True)
    if re.search(r"[\s,]", str(out_dir)):
        raise GuestError(f"out_dir must not contain white space or commas: {out_dir}")
    image = image or ensure_guest_image()
    (out_dir / "payload.sh").write_text(script)
    wrapper = out_dir / "guest-wrapper.sh"
    guest_env = {k: os.environ[k] for k in PASS_ENV if k in os.environ}
    guest_env.update(env or {})
    wrapper.write_text(_wrapper_script(guest_env))
    wrapper.chmod(0o755)
    qemu = [
        "timeout", "--kill-after=5", str(max(1, math.ceil(timeout_s))), _qemu(),
        "-accel", accel, "-m", str(memory_mb), "-smp", str(smp), "-cpu", cpu,
        "-nodefaults", "-no-user-config", "-display", "none", "-serial", "stdio",
        "-no-reboot", "-kernel", str(image.kernel), "-initrd", str(image.initrd),
        "-append", f"console=ttyS0 quiet panic=-1 guestcmd={wrapper}",
        "-fsdev", "local,id=r,path=/,security_model=passthrough,readonly=on,multidevs=remap",
        "-device", "virtio-9p-pci,fsdev=r,mount_tag=hostroot",
        "-fsdev", f"local,id=o,path={out_dir},security_model=none",
        "-device", "virtio-9p-pci,fsdev=o,mount_tag=outdir",
    ]
    chunks: list[bytes] = []
    boot_at: list[float] = []
    t0 = time.perf_counter()
    proc = subprocess.Popen(qemu, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)

    def pump() -> None:
        assert proc.stdout is not None
        seen = b""
        for chunk in iter(lambda: proc.stdout.read1(4096), b""):
            chunks.append(chunk)
            if not boot_at:
                seen = (seen + chunk)[-4096:]
                if START_MARK.encode() in seen:
                    boot_at.append(time.perf_counter() - t0)

    reader = threading.Thread(target=pump, daemon=True)
    reader.start()
    try:
        rc = proc.wait(timeout=timeout_s + 15)
    except subprocess.TimeoutExpired:
        proc.kill()
        rc = proc.wait()
    wall = time.perf_counter() - t0
    reader.join(timeout=5)
    console = b"".join(chunks).decode("utf-8", "replace").replace("\r\n", "\n")
    status = _read_float(out_dir / "exit_status")
    setup_error = None
    if (out_dir / "setup_error").exists():
        setup_error = (out_dir / "setup_error").read_text().strip()
    return GuestResult(
        out_dir=out_dir, console=console,
        exit_status=None if status is None else int(status),
        qemu_returncode=rc, timed_out=rc in (124, 137) or wall > timeout_s,
        wall_s=wall, boot_s=boot_at[0] if boot_at else None,
        guest_uptime_at_start_s=_read_float(out_dir / "uptime_at_start"),
        setup_error=setup_error)


# ---------------------------------------------------------------------------------------
# project commands


def _project_scripts(repo: Path) -> dict[str, str]:
    """``[project.scripts]`` of the repo's pyproject.toml: name -> ``module:function``."""
    text = (repo / "pyproject.toml").read_text()
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        table = re.search(r"^\[project\.scripts\]\n(.*?)(?:^\[|\Z)", text, re.M | re.S)
        pairs = re.findall(r'^([\w.-]+)\s*=\s*"([^"]+)"', table.group(1) if table else "", re.M)
        return dict(pairs)
    return dict(tomllib.loads(text).get("project", {}).get("scripts", {}))


def project_command(name: str, *args: str, python: str | None = None,
                    repo: Path = REPO_ROOT) -> list[str]:
    """An argv that runs the project's console script ``name`` without it being installed.

    ``project_command("hil-run", "--rate", "200")`` gives ``[python, "-c", <import
    hil.cli and call main()>, "--rate", "200"]``, run by ``python`` (default: the test's
    own interpreter) with the repo on ``PYTHONPATH``.
    """
    scripts = _project_scripts(Path(repo))
    if name not in scripts:
        raise GuestError(f"{name} is not in [project.scripts] of {repo}/pyproject.toml")
    module, _, func = scripts[name].partition(":")
    code = (f"import sys; sys.argv[0] = {name!r}; from {module} import {func} as _m; "
            f"sys.exit(_m())")
    return [python or sys.executable, "-c", code, *args]


def _resolve(cmd: Sequence[str], python: str, repo: Path) -> list[str]:
    if cmd and cmd[0] in _project_scripts(repo):
        return project_command(cmd[0], *cmd[1:], python=python, repo=repo)
    return list(cmd)


def run_project_command_in_guest(
        cmd: Sequence[str], out_dir: Path, timeout_s: float = 60.0, *,
        background: Sequence[Sequence[str]] = (), wait_for_can: bool = True,
        ready_timeout_s: float = 60.0, settle_s: float = 0.0, stop_grace_s: float = 5.0,
        env: Mapping[str, str] | None = None, python: str | None = None,
        repo: Path = REPO_ROOT, image: GuestImage | None = None,
        **qemu_options) -> GuestResult:
    """Run a project command on real SocketCAN (``vcan0``) in the guest.

    ``cmd`` and each ``background`` command may name a console script of the project
    (``hil-run``, ``ecu-run``, ...): it is run by ``python`` (default ``sys.executable``)
    with ``PYTHONPATH`` set to ``repo``, so nothing needs installing; the directory of
    ``python`` leads ``PATH``. The working directory is ``/run/out`` (the host's ``out_dir``).

    The ``background`` commands start first, one by one (output in ``/run/out/bg<i>.log``).
    With ``wait_for_can`` the next one starts only once the previous has opened a CAN socket
    on ``vcan0`` (a new receiver in ``/proc/net/can/rcvlist_*``), or it exited, or
    ``ready_timeout_s`` [s] passed: Python starts about 20 times slower in the guest. After a
    further ``settle_s`` [s] ``cmd`` runs in the foreground; then every background command
    gets SIGINT, up to ``stop_grace_s`` [s] to exit (then SIGKILL), and its exit status goes
    to ``bg<i>.status``. ``cmd_uptime`` holds the guest uptime [s] when ``cmd`` started and
    ended. The result's ``exit_status`` is ``cmd``'s; ``qemu_options`` go to
    :func:`run_in_guest` (``memory_mb``, ``smp``, ``cpu``, ``accel``). Example::

        run_project_command_in_guest(
            ["hil-run", "--interface", "socketcan", "--channel", "vcan0", "--rate", "200",
             "--duration", "2", "--out", "/run/out/run"],
            out_dir, timeout_s=180,
            background=[["ecu-run", "--interface", "socketcan", "--channel", "vcan0"]])
    """
    python = python or sys.executable
    repo = Path(repo).resolve()
    q = shlex.quote
    lines = ["#!/bin/sh",
             f"export PYTHONPATH={q(str(repo))}${{PYTHONPATH:+:$PYTHONPATH}}",
             f"export PATH={q(str(Path(python).parent))}:$PATH",
             "nrx() { cat /proc/net/can/rcvlist_* 2>/dev/null | grep -c ' vcan0 '; }"]
    lines += [f"export {k}={q(v)}" for k, v in (env or {}).items()]
    ready_ticks = max(1, int(ready_timeout_s / 0.2))
    for i, bg in enumerate(background):
        argv = " ".join(q(a) for a in _resolve(bg, python, repo))
        lines += ["N0=$(nrx)", f"{argv} > /run/out/bg{i}.log 2>&1 &", f"BG{i}=$!"]
        if wait_for_can:
            lines.append(
                f'n=0; while [ "$(nrx)" -le "$N0" ] && kill -0 $BG{i} 2>/dev/null '
                f"&& [ $n -lt {ready_ticks} ]; do sleep 0.2; n=$((n + 1)); done")
    if background and settle_s > 0:
        lines.append(f"sleep {settle_s:g}")
    lines += ["cut -d' ' -f1 /proc/uptime > /run/out/cmd_uptime",
              " ".join(q(a) for a in _resolve(cmd, python, repo)),
              "RC=$?",
              "cut -d' ' -f1 /proc/uptime >> /run/out/cmd_uptime"]
    grace_ticks = max(1, int(stop_grace_s * 10))
    for i in range(len(background)):
        lines += [
            f"kill -INT $BG{i} 2>/dev/null",
            f"n=0; while kill -0 $BG{i} 2>/dev/null && [ $n -lt {grace_ticks} ]; do "
            "sleep 0.1; n=$((n + 1)); done",
            f"kill -KILL $BG{i} 2>/dev/null",
            f"wait $BG{i}; echo $? > /run/out/bg{i}.status",
        ]
    lines.append("exit $RC")
    return run_in_guest("\n".join(lines) + "\n", out_dir, timeout_s, image=image,
                        **qemu_options)
