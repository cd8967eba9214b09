# The QEMU guest of scripts/vcan-sandbox (--kernel qemu | qemu-rt), sourced by it: a Debian kernel (linux-image-amd64
# or linux-image-rt-amd64, unpacked with dpkg-deb, no root needed) booted in QEMU with a busybox initramfs that
# mounts the host's / over 9p and hands over to the same guest-init as the UML guest. Two vCPUs and a real x86
# kernel, for what needs real time; instructions run ~10x slower than on the host (TCG). See docs/sandbox.md.
# Uses from scripts/vcan-sandbox: PROG, EXIT_*, KILL_GRACE_S, HOST_BACKSTOP_S, BOOT_TEST_TIMEOUT_S, die, note,
# apt_mirror, apt_download, copy_can_modules, boot_failure_line, prepare_run_dir, await_guest, and the variables
# timeout_s, mem, cmd, work_dir, run_dir, guest_pid, mirror, fetch_failures, boot_tests.

readonly INITRAMFS_INIT=$SCRIPT_DIR/sandbox/initramfs-init
# What the initramfs needs to mount the host's root file system (their dependencies come with them, in the order
# modprobe --show-depends gives).
readonly QEMU_BOOT_MODULES=(virtio_pci 9pnet_virtio 9p)

qemu_cache_dir=${TANK_QEMU_CACHE:-${XDG_CACHE_HOME:-${HOME:-$(getent passwd "$(id -u)" | cut -d: -f6)}/.cache}/tankhil/qemu}
qemu_flavour=amd64
qemu_exe=${TANK_QEMU:-qemu-system-x86_64}
qemu_cpus=${TANK_QEMU_CPUS:-2}
# KVM would be much faster, but on the machines this was built on (Firecracker VMs, no nested vmx) a KVM guest
# hangs after "Booting from ROM"; TCG with one host thread per vCPU works everywhere.
qemu_accel=${TANK_QEMU_ACCEL:-tcg,thread=multi}

# Prints the cached entry of the current flavour, if it is complete.
qemu_cached_entry() {
  local name dir
  [[ -r $qemu_cache_dir/current-$qemu_flavour ]] || return 1
  name=$(<"$qemu_cache_dir/current-$qemu_flavour")
  dir=$qemu_cache_dir/kernels/$name
  [[ -n $name && -r $dir/vmlinux && -r $dir/base.cpio.gz && -x $dir/busybox && -d $dir/modules ]] || return 1
  printf '%s\n' "$dir"
}

# Copies kernel module file $1 (.ko, .ko.xz or .ko.zst) uncompressed to $2: busybox's insmod takes only .ko.
copy_module() {
  case $1 in
    *.ko.xz) xz -dc -- "$1" >"$2" ;;
    *.ko.zst) zstd -qdc -- "$1" >"$2" ;;
    *) cp -- "$1" "$2" ;;
  esac
}

# Prints the path of a static busybox: the host's (package busybox-static), else one downloaded from suite $1.
static_busybox() {
  local suite=$1 deb
  if dpkg-query -W -f='${Status}' busybox-static 2>/dev/null | grep -q "install ok installed" &&
    [[ -x /bin/busybox ]]; then
    printf '/bin/busybox\n'
    return 0
  fi
  apt_download busybox-static "$suite" "$work_dir/busybox-deb" >&2 || return 1
  deb=$(printf '%s\n' "$work_dir"/busybox-deb/busybox-static_*.deb | head -n 1)
  dpkg-deb -x "$deb" "$work_dir/busybox" || return 1
  printf '%s\n' "$work_dir/busybox/bin/busybox"
}

# Writes the kernel ELF inside bzImage $1 to $2. QEMU boots that directly through its PVH entry point
# (CONFIG_PVH), skipping the firmware's real-mode loader and the kernel's self-decompression: under TCG the xz
# decompression of a bzImage alone takes 7-8 s, the PVH boot less than one.
extract_vmlinux() {
  local bzimage=$1 out=$2 offset magic tool
  for magic in '\xfd7zXZ\x00:xz -dc' '\x28\xb5\x2f\xfd:zstd -qdc' '\x1f\x8b\x08:gzip -dc'; do
    tool=${magic#*:}
    command -v "${tool%% *}" >/dev/null || continue
    while read -r offset; do
      # Trailing data after the compressed kernel makes the tool complain; what counts is an ELF file.
      tail -c +$((offset + 1)) -- "$bzimage" | $tool >"$out" 2>/dev/null || true
      [[ $(head -c 4 -- "$out" | od -An -c | tr -d ' ') == 177ELF ]] && return 0
    done < <(LC_ALL=C grep -obUaP -- "${magic%%:*}" "$bzimage" | cut -d: -f1 | head -n 4)
  done
  rm -f -- "$out"
  return 1
}

# Builds the cached part of the initramfs of kernel tree $1 (an unpacked linux-image package of Debian suite $4),
# version $2, in cache entry $3: base.cpio.gz (busybox, the boot modules and their order) and busybox, which
# makes the other part, /init, at each boot (run_qemu), so that the cache holds no script of the repository.
make_initramfs() {
  local root=$1 version=$2 entry=$3 suite=$4 tree=$work_dir/initramfs busybox moddir line path name
  local -a order=()
  moddir=$root/lib/modules/$version
  [[ -d $moddir ]] || moddir=$root/usr/lib/modules/$version
  busybox=$(static_busybox "$suite") || {
    printf 'no static busybox: install busybox-static, or let apt-get download it\n' >&2
    return 1
  }
  # The package has no modules.dep (its postinst runs depmod): make one in the unpacked tree to learn the order.
  depmod -b "${moddir%/lib/modules/*}" "$version" || return 1
  rm -rf -- "$tree"
  mkdir -p -- "$tree/bin" "$tree/modules"
  cp -- "$busybox" "$tree/bin/busybox"
  cp -- "$busybox" "$entry/busybox"
  chmod 755 "$tree/bin/busybox" "$entry/busybox"
  for name in "${QEMU_BOOT_MODULES[@]}"; do
    while read -r line; do
      [[ $line == insmod\ * ]] || continue
      path=${line#insmod }
      path=${path%% *}
      local base=${path##*/}
      base=${base%.xz}
      base=${base%.zst}
      [[ -e $tree/modules/$base ]] && continue
      copy_module "$path" "$tree/modules/$base" || return 1
      order+=("$base")
    done < <(modprobe -d "${moddir%/lib/modules/*}" -S "$version" --show-depends "$name")
  done
  ((${#order[@]})) || {
    printf 'modprobe found none of %s in %s\n' "${QEMU_BOOT_MODULES[*]}" "$moddir" >&2
    return 1
  }
  printf '%s\n' "${order[@]}" >"$tree/modules/order"
  (cd "$tree" && find . | "$busybox" cpio -o -H newc 2>/dev/null | gzip -1 >"$entry/base.cpio.gz") || return 1
}

# Downloads Debian's linux-image-<flavour> from suite $1, makes its cache entry (vmlinuz, initramfs, the CAN
# modules), boots it once and adopts it when it works.
qemu_try_suite() {
  local suite=$1 meta kernel_pkg deb root version entry name log rc=0
  apt_download "linux-image-$qemu_flavour" "$suite" "$work_dir/meta-$suite" || return 1
  meta=$(printf '%s\n' "$work_dir/meta-$suite"/linux-image-*.deb | head -n 1)
  # The metapackage depends on the versioned image package, e.g. linux-image-6.1.0-50-amd64 (= 6.1.176-1).
  kernel_pkg=$(dpkg-deb -f "$meta" Depends | tr ',' '\n' | awk '$1 ~ /^linux-image-[0-9]/ { print $1; exit }')
  [[ -n $kernel_pkg ]] || {
    fetch_failures+=("$suite: linux-image-$qemu_flavour names no kernel package")
    return 1
  }
  apt_download "$kernel_pkg" "$suite" "$work_dir/kernel-$suite" || return 1
  deb=$(printf '%s\n' "$work_dir/kernel-$suite/${kernel_pkg}"_*.deb | head -n 1)
  root=$work_dir/root-$suite
  rm -rf -- "$root"
  note "unpacking $kernel_pkg"
  dpkg-deb -x "$deb" "$root" || return 1
  rm -f -- "$deb"
  version=${kernel_pkg#linux-image-}
  name=debian-$suite-$version
  entry=$qemu_cache_dir/kernels/$name
  rm -rf -- "$entry"
  mkdir -p -- "$entry/modules"
  local moddir=$root/lib/modules/$version
  [[ -d $moddir ]] || moddir=$root/usr/lib/modules/$version
  if ! extract_vmlinux "$root/boot/vmlinuz-$version" "$entry/vmlinux" || ! copy_can_modules "$moddir/kernel" "$entry/modules" ||
    ! make_initramfs "$root" "$version" "$entry" "$suite"; then
    rm -rf -- "$entry" "$root"
    fetch_failures+=("$suite: cannot build the cache entry from $kernel_pkg")
    return 1
  fi
  rm -rf -- "$root"
  boot_tests=$((boot_tests + 1))
  log=$work_dir/boot-$name.log
  (
    quiet=1
    timeout_s=$BOOT_TEST_TIMEOUT_S
    cmd=(true)
    run_dir=""
    guest_pid=""
    work_dir=""
    run_qemu "$entry"
  ) >"$log" 2>&1 || rc=$?
  if ((rc != 0)); then
    rm -rf -- "$entry"
    fetch_failures+=("$suite: $name failed its boot test: $(boot_failure_line "$log")")
    return 1
  fi
  printf '%s\n' "$name" >"$qemu_cache_dir/current-$qemu_flavour.part"
  mv -- "$qemu_cache_dir/current-$qemu_flavour.part" "$qemu_cache_dir/current-$qemu_flavour"
  note "kernel $name boots; cached in $entry"
}

# Sets kernel_entry to the QEMU kernel to boot, obtaining one if needed; dies with the reason when none can be had.
qemu_kernel() {
  command -v "$qemu_exe" >/dev/null || die "--kernel $kernel needs QEMU: $qemu_exe is missing (apt-get install" \
    "qemu-system-x86; scripts/setup does), or set TANK_QEMU to its path"
  if kernel_entry=$(qemu_cached_entry); then
    return 0
  fi
  mkdir -p -- "$qemu_cache_dir/kernels" || die "cannot create the kernel cache $qemu_cache_dir"
  local lock_fd
  exec {lock_fd}>"$qemu_cache_dir/lock"
  if ! flock -n "$lock_fd"; then
    note "waiting for another $PROG to finish preparing the kernel cache"
    flock "$lock_fd"
  fi
  if kernel_entry=$(qemu_cached_entry); then
    exec {lock_fd}>&-
    return 0
  fi
  local tool
  for tool in apt-get dpkg-deb depmod modprobe gzip; do
    command -v "$tool" >/dev/null || die "no $qemu_flavour kernel is cached, and $tool is missing to make one" \
      "(apt-get install apt dpkg kmod gzip)"
  done
  work_dir=$(mktemp -d "$qemu_cache_dir/tmp.XXXXXX")
  mirror=${TANK_QEMU_MIRROR:-${TANK_UML_MIRROR:-$(apt_mirror || true)}}
  [[ -n $mirror ]] || die "no QEMU kernel is cached, and no Debian mirror is configured in /etc/apt (set" \
    "TANK_QEMU_MIRROR=URI)"
  local -a suites
  read -r -a suites <<<"${TANK_QEMU_SUITES:-bookworm}"
  note "no QEMU kernel cached: fetching Debian's linux-image-$qemu_flavour (once, ~70 MB; cached in $qemu_cache_dir)"
  local suite
  for suite in "${suites[@]}"; do
    if qemu_try_suite "$suite"; then
      kernel_entry=$(qemu_cached_entry) || die "internal error: cache entry vanished"
      exec {lock_fd}>&-
      return 0
    fi
  done
  local failures
  failures=$(IFS=';' && printf '%s' "${fetch_failures[*]:-no suite given}")
  die "could not make a QEMU kernel from Debian's linux-image-$qemu_flavour ($failures)" \
    "from $mirror. Check that this machine reaches the mirror (or set TANK_QEMU_MIRROR), then run again; once" \
    "cached, no network is needed."
}

# Boots kernel entry $1 in QEMU with CMD as the guest's job and exits with CMD's status.
run_qemu() {
  local entry=$1
  prepare_run_dir "$entry"
  # The initramfs: an archive holding this repository's initramfs-init as /init, then the cached one (the kernel
  # unpacks concatenated archives in order; an uncompressed one must come before a compressed one).
  mkdir "$run_dir/initramfs"
  cp -- "$INITRAMFS_INIT" "$run_dir/initramfs/init"
  chmod 755 "$run_dir/initramfs/init"
  (cd "$run_dir/initramfs" && echo init | "$entry/busybox" cpio -o -H newc 2>/dev/null >"$run_dir/initrd") &&
    cat -- "$entry/base.cpio.gz" >>"$run_dir/initrd" || die "cannot make the initramfs in $run_dir"
  # No network card, no disk, no display: the kernel console goes to RUN/console.log through the serial port,
  # QEMU's own messages to RUN/qemu.log. -no-reboot with panic=-1: a panicking guest makes QEMU exit at once.
  # The 9p share host0 is the host's /, so RUN and every file are seen at the same paths inside (multidevs=remap:
  # the host's / spans several file systems, whose inode numbers would otherwise collide); the share "run" is
  # RUN itself, mounted without the page cache (initramfs-init says why).
  # Kernel command line, for speed under TCG, which translates guest code into host code once per code page and
  # address: mitigations=off, as the guest runs only the caller's own processes and the Meltdown page-table
  # isolation costs two TLB flushes per system call; norandmaps, so that every process maps its libraries at the
  # same addresses and reuses their translations (3 s instead of 12 s to start Python with numpy);
  # cryptomgr.notests skips the crypto self-tests (1 s of boot); tsc=reliable, because TCG derives every vCPU's
  # TSC from the host's clock (they cannot drift apart), while the kernel, failing to see that, would fall back
  # to the HPET, whose every read is an emulated device access (clock_gettime 6 us instead of 1.7 us).
  local append="console=ttyS0 quiet panic=-1 mitigations=off norandmaps cryptomgr.notests tsc=reliable"
  append+=" ${TANK_QEMU_APPEND:+$TANK_QEMU_APPEND }tank.run=$run_dir"
  local -a qemu_args=(-nodefaults -no-user-config -display none -no-reboot -accel "$qemu_accel" -cpu max
    -smp "$qemu_cpus" -m "$mem" -kernel "$entry/vmlinux" -initrd "$run_dir/initrd"
    -append "$append"
    -fsdev "local,id=host0,path=/,security_model=none,multidevs=remap"
    -device "virtio-9p-pci,fsdev=host0,mount_tag=host0"
    -fsdev "local,id=run,path=$run_dir,security_model=none" -device "virtio-9p-pci,fsdev=run,mount_tag=run"
    -serial "file:$run_dir/console.log")
  : >"$run_dir/console.log"
  timeout --kill-after="$KILL_GRACE_S" $((timeout_s + KILL_GRACE_S + HOST_BACKSTOP_S)) "$qemu_exe" "${qemu_args[@]}" \
    </dev/null >"$run_dir/qemu.log" 2>&1 &
  guest_pid=$!
  await_guest "the QEMU guest (kernel ${entry##*/})" "$entry"
}
