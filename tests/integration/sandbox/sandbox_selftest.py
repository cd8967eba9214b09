#!/usr/bin/env python3
"""Host-side checks of scripts/vcan-sandbox (CTest label "sandbox"): each case boots the sandbox itself.

Usage: sandbox_selftest.py [--kernel uml|qemu] SANDBOX CASE, with SANDBOX the path of scripts/vcan-sandbox and
CASE one of the names in CASES; --kernel qemu runs the case against the QEMU guest (scripts/vcan-sandbox --kernel
qemu), with timeouts that allow for its longer boot. Exits 0 when the case passes, 1 with the reason on stderr
when it fails.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence

# Exit statuses documented in scripts/vcan-sandbox --help.
EXIT_TIMEOUT = 124
EXIT_SANDBOX = 125
# Upper bound for one sandbox run that should finish at once (boot ~1 s, plus a first-time kernel fetch), s.
RUN_LIMIT_S = 240.0
# The guest under test: "uml" or "qemu" (set by --kernel). Every sandbox invocation gets KERNEL_ARGS first.
KERNEL = "uml"
KERNEL_ARGS: list[str] = []
sandbox_path = ""
# --timeout given in the timeout cases, s: it counts the boot, which takes the QEMU guest 5-15 s.
TIMEOUT_S = {"uml": 5, "qemu": 20}


def qemu_cache() -> str:
    return os.environ.get("TANK_QEMU_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "tankhil", "qemu"
    )


class CaseFailed(Exception):
    """A check of the case did not hold."""


def run(
    sandbox: str, args: Sequence[str], env: dict[str, str] | None = None, close_stdin: bool = False
) -> subprocess.CompletedProcess[str]:
    """Runs the sandbox with ARGS and returns its status and output."""
    preexec: Callable[[], None] | None = (lambda: os.close(0)) if close_stdin else None
    return subprocess.run(
        [sandbox, *KERNEL_ARGS, *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=RUN_LIMIT_S,
        stdin=None if close_stdin else subprocess.DEVNULL,
        preexec_fn=preexec,
        check=False,
    )


def expect(condition: bool, what: str, result: subprocess.CompletedProcess[str] | None = None) -> None:
    if condition:
        return
    detail = ""
    if result is not None:
        detail = f"\nexit status {result.returncode}\nstdout: {result.stdout!r}\nstderr: {result.stderr!r}"
    raise CaseFailed(what + detail)


def case_false(sandbox: str) -> None:
    result = run(sandbox, ["--quiet", "--", "false"])
    expect(result.returncode == 1, "'false' must give exit status 1", result)


def case_exit7(sandbox: str) -> None:
    result = run(sandbox, ["--quiet", "--", "sh", "-c", "exit 7"])
    expect(result.returncode == 7, "'sh -c \"exit 7\"' must give exit status 7", result)


def case_signal(sandbox: str) -> None:
    result = run(sandbox, ["--quiet", "--", "sh", "-c", "kill -KILL $$"])
    expect(result.returncode == 128 + 9, "a CMD killed by SIGKILL must give exit status 137", result)


def case_timeout(sandbox: str) -> None:
    limit = TIMEOUT_S[KERNEL]
    start = time.monotonic()
    result = run(sandbox, ["--quiet", "--timeout", str(limit), "--", "sleep", "1000"])
    elapsed_s = time.monotonic() - start
    expect(result.returncode == EXIT_TIMEOUT, "a hanging CMD must be stopped with exit status 124", result)
    expect(f"vcan-sandbox: CMD timed out after {limit} s" in result.stderr, "the timeout message is missing", result)
    expect(elapsed_s < limit + 15, f"stopping took {elapsed_s:.1f} s, expected about {limit} s", result)


def case_timeout_sigterm(sandbox: str) -> None:
    """At the timeout CMD gets SIGTERM first, so a process can shut down cleanly (and say so)."""
    # GNU timeout signals CMD and then its whole process group, so sh may see SIGTERM twice: the trap ignores
    # the second one, or a race would decide whether the line is printed once or twice.
    script = "trap \"trap '' TERM; echo got-sigterm; exit 3\" TERM; sleep 1000 & wait"
    result = run(sandbox, ["--quiet", "--timeout", str(TIMEOUT_S[KERNEL]), "--", "sh", "-c", script])
    expect(result.returncode == EXIT_TIMEOUT, "a CMD stopped at the timeout must give exit status 124", result)
    expect(result.stdout == "got-sigterm\n", "CMD must receive SIGTERM at the timeout", result)


def case_own_124(sandbox: str) -> None:
    """A CMD that exits 124 by itself is not reported as timed out."""
    result = run(sandbox, ["--quiet", "--", "sh", "-c", "exit 124"])
    expect(result.returncode == EXIT_TIMEOUT, "CMD's own status 124 must come through", result)
    expect("timed out" not in result.stderr, "CMD's own status 124 is no timeout", result)


def case_output(sandbox: str) -> None:
    script = "echo to-stdout; echo to-stderr >&2; printf 'no newline'"
    result = run(sandbox, ["--quiet", "--", "sh", "-c", script])
    expect(result.returncode == 0, "the CMD must succeed", result)
    # Exact match: no kernel console line may leak into CMD's stdout.
    expect(result.stdout == "to-stdout\nno newline", "stdout must be CMD's stdout, exactly", result)
    expect(result.stderr == "to-stderr\n", "stderr must be CMD's stderr, exactly", result)


def case_dev_stdout(sandbox: str) -> None:
    """Writing to /dev/stdout and /dev/stderr (a reopen, as tee and many scripts do) loses nothing."""
    script = "echo one; echo two >/dev/stdout; echo three; echo err-one >&2; echo err-two >/dev/stderr"
    result = run(sandbox, ["--quiet", "--", "sh", "-c", script])
    expect(result.returncode == 0, "the CMD must succeed", result)
    expect(result.stdout == "one\ntwo\nthree\n", "every line written to stdout must arrive, in order", result)
    expect(result.stderr == "err-one\nerr-two\n", "every line written to stderr must arrive, in order", result)


def case_daemon(sandbox: str) -> None:
    """A process that left CMD's process group and keeps its stdout open does not hold the sandbox up."""
    start = time.monotonic()
    result = run(sandbox, ["--quiet", "--", "sh", "-c", "setsid sleep 1000 & echo started"])
    elapsed_s = time.monotonic() - start
    expect(result.returncode == 0 and result.stdout == "started\n", "the CMD must succeed", result)
    expect(elapsed_s < 30.0, f"the sandbox took {elapsed_s:.1f} s to end after CMD", result)


def case_streaming(sandbox: str) -> None:
    """The first line must reach the host while CMD still runs, not only once the guest has stopped."""
    proc = subprocess.Popen(
        [sandbox, *KERNEL_ARGS, "--quiet", "--", "sh", "-c", "echo first; sleep 4; echo second"],
        stdout=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        text=True,
    )
    assert proc.stdout is not None
    first = proc.stdout.readline()
    first_at = time.monotonic()
    rest = proc.stdout.read()
    end_at = time.monotonic()
    status = proc.wait(timeout=RUN_LIMIT_S)
    expect(status == 0, f"the CMD must succeed, got exit status {status}")
    expect(first == "first\n" and rest == "second\n", f"unexpected output {first!r} {rest!r}")
    expect(end_at - first_at >= 3.0, f"'first' arrived only {end_at - first_at:.1f} s before the end: not streamed")


def case_cwd_env(sandbox: str) -> None:
    probe = "spaces and 'quotes' \"double\" $dollar\nnewline"
    env = dict(os.environ, TANK_SANDBOX_PROBE=probe)
    script = 'printf "%s\\0" "$PWD" "$TANK_SANDBOX_PROBE" "$TANK_IN_SANDBOX" "$1"'
    result = run(sandbox, ["--quiet", "--", "sh", "-c", script, "sh", "arg with space"], env=env)
    expect(result.returncode == 0, "the CMD must succeed", result)
    fields = result.stdout.split("\0")
    expected = [os.getcwd(), probe, "1", "arg with space", ""]
    expect(fields == expected, f"expected cwd, TANK_SANDBOX_PROBE, TANK_IN_SANDBOX, $1 = {expected!r}", result)


def case_stdin_closed(sandbox: str) -> None:
    result = run(sandbox, ["--quiet", "--", "true"], close_stdin=True)
    expect(result.returncode == 0, "the sandbox must work when its stdin is closed (as in CI)", result)


def case_mode_line(sandbox: str) -> None:
    result = run(sandbox, ["--", "true"])
    expect(result.returncode == 0, "the CMD must succeed", result)
    lines = [line for line in result.stderr.splitlines() if line.startswith("vcan-sandbox: mode ")]
    expect(len(lines) == 1, "exactly one 'vcan-sandbox: mode ...' line is expected on stderr", result)
    if not os.path.exists("/sys/class/net/vcan0"):
        expect(lines[0].startswith(f"vcan-sandbox: mode {KERNEL} ("), f"the mode line must name {KERNEL}", result)


def case_bad_usage(sandbox: str) -> None:
    for args, needle in (
        (["--timeout", "soon", "--", "true"], "--timeout 'soon'"),
        (["--mode", "vm", "--", "true"], "--mode 'vm'"),
        (["--kernel", "xen", "--", "true"], "--kernel 'xen'"),
        (["--"], "no CMD given"),
    ):
        result = run(sandbox, args)
        expect(result.returncode == EXIT_SANDBOX, f"{args} must give exit status 125", result)
        expect(needle in result.stderr, f"{args}: the error must name the problem ({needle!r})", result)


def fake_qemu_cache(cache: str, corrupt: str) -> dict[str, str]:
    """Fills folder cache with a QEMU kernel entry made of the real cached one (booting it once first), with the
    file corrupt (a path inside the entry) replaced by garbage; returns the environment that uses it."""
    result = run(sandbox_path, ["--quiet", "--mode", "guest", "--", "true"])
    expect(result.returncode == 0, "the sandbox must boot in QEMU", result)
    with open(os.path.join(qemu_cache(), "current-amd64"), encoding="utf-8") as current:
        real = os.path.join(qemu_cache(), "kernels", current.read().strip())
    entry = os.path.join(cache, "kernels", "fake")
    os.makedirs(entry)
    for name in os.listdir(real):
        if name == "modules":
            shutil.copytree(os.path.join(real, name), os.path.join(entry, name))
        else:
            os.symlink(os.path.join(real, name), os.path.join(entry, name))
    if os.path.islink(os.path.join(entry, corrupt)):
        os.unlink(os.path.join(entry, corrupt))
    with open(os.path.join(entry, corrupt), "w", encoding="utf-8") as bad:
        bad.write("not what it should be\n")
    with open(os.path.join(cache, "current-amd64"), "w", encoding="utf-8") as current:
        current.write("fake\n")
    return dict(os.environ, TANK_QEMU_CACHE=cache)


def case_boot_failure(sandbox: str) -> None:
    """A kernel that never reaches init gives status 125 and the reason, whatever CMD would have done."""
    if KERNEL == "qemu":
        with tempfile.TemporaryDirectory() as cache:
            result = run(sandbox, ["--mode", "guest", "--", "true"], env=fake_qemu_cache(cache, "vmlinux"))
        expect(result.returncode == EXIT_SANDBOX, "a kernel that cannot boot must give exit status 125", result)
        expect(
            "did not reach its init" in result.stderr and "QEMU said:" in result.stderr,
            "the boot failure and QEMU's reason must be reported",
            result,
        )
        return
    env = dict(os.environ, TANK_UML_KERNEL="/bin/false", TANK_UML_MODULES="/")
    result = run(sandbox, ["--mode", "uml", "--", "true"], env=env)
    expect(result.returncode == EXIT_SANDBOX, "a kernel that cannot boot must give exit status 125", result)
    expect("did not reach its init" in result.stderr, "the boot failure must be reported", result)


def case_nested(sandbox: str) -> None:
    """Inside the sandbox vcan0 exists, so a sandbox started there runs its CMD natively, with no second boot."""
    result = run(sandbox, ["--quiet", "--", sandbox, *KERNEL_ARGS, "--", "sh", "-c", "exit 5"])
    expect(result.returncode == 5, "the inner CMD's status must come through both sandboxes", result)
    expect("vcan-sandbox: mode native" in result.stderr, "the inner sandbox must choose native mode", result)


def case_native(sandbox: str) -> None:
    """Native mode, on a host without vcan: a stand-in 'ip' on PATH reports vcan0 as up."""
    with tempfile.TemporaryDirectory() as fake_bin:
        fake_ip = os.path.join(fake_bin, "ip")
        with open(fake_ip, "w", encoding="utf-8") as script:
            script.write(
                '#!/bin/sh\n[ "$*" = "-o link show dev vcan0" ] || exit 1\n'
                'echo "9: vcan0: <NOARP,UP,LOWER_UP> mtu 72 qdisc noqueue state UNKNOWN"\n'
            )
        os.chmod(fake_ip, 0o755)
        env = dict(os.environ, PATH=fake_bin + os.pathsep + os.environ.get("PATH", ""))
        result = run(sandbox, ["--mode", "native", "--", "sh", "-c", 'echo "$TANK_IN_SANDBOX"; exit 3'], env=env)
        expect(result.returncode == 3, "native mode must return CMD's status", result)
        expect(result.stdout == "1\n", "native mode must set TANK_IN_SANDBOX=1", result)
        expect("vcan-sandbox: mode native (vcan0 exists and is up)" in result.stderr, "mode line missing", result)
        result = run(sandbox, ["--mode", "native", "--timeout", "1", "--", "sleep", "100"], env=env)
        expect(result.returncode == EXIT_TIMEOUT, "native mode must stop a hanging CMD with status 124", result)
        expect("vcan-sandbox: CMD timed out after 1 s" in result.stderr, "the timeout message is missing", result)


def case_qemu_fetch(sandbox: str) -> None:
    """A first run on an empty cache downloads Debian's linux-image-amd64 (~70 MB), makes the initramfs and boots;
    a later run boots from the cache without network access (checked where a network namespace can be made).
    The cache lock is the same code as UML's, which case_fetch tests with two runs at once; here one run at a
    time, as a machine should not run two of these slow guests together."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, TANK_QEMU_CACHE=cache)
        args = [sandbox, *KERNEL_ARGS, "--mode", "guest", "--", "sh", "-c", "ip -o link show dev vcan0; uname -r"]
        result = subprocess.run(args, env=env, capture_output=True, text=True, timeout=RUN_LIMIT_S, check=False)
        expect(result.returncode == 0 and "vcan0" in result.stdout, "a first run must succeed", result)
        expect("fetching Debian's linux-image-amd64" in result.stderr, "the first run must fetch the kernel", result)
        with open(os.path.join(cache, "current-amd64"), encoding="utf-8") as current:
            entry = os.path.join(cache, "kernels", current.read().strip())
        expect(result.stdout.split()[-1] in entry, f"the kernel that ran must be the cached {entry}", result)
        expect(not [name for name in os.listdir(cache) if name.startswith("tmp.")], "temporary folders are left")
        size_mb = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(cache) for f in fs) / 1e6
        expect(size_mb < 120, f"the cache holds {size_mb:.0f} MB: the unpacked package must not be kept")
        offline = subprocess.run(["unshare", "--net", "true"], capture_output=True, check=False).returncode == 0
        command = ["unshare", "--net", *args] if offline else args
        result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=RUN_LIMIT_S, check=False)
        expect(result.returncode == 0, "a run from the filled cache must succeed (without network)", result)
        expect("fetching" not in result.stderr, "a run from the filled cache must not fetch", result)


def case_guest(sandbox: str) -> None:
    """What the QEMU guest is for: two CPUs and Debian's x86 kernel (UML: one CPU), with the bus and LCM multicast
    working inside (the vcan tests of this folder, run in the guest)."""
    here = os.path.dirname(os.path.abspath(__file__))
    repo = os.path.dirname(os.path.dirname(os.path.dirname(here)))
    venv_python = os.path.join(repo, ".venv", "bin", "python")
    script = (
        f"nproc; uname -r; {os.path.join(here, 'vcan_candump.sh')} && {venv_python} {os.path.join(here, 'vcan_lcm.py')}"
    )
    result = run(sandbox, ["--quiet", "--mode", "guest", "--", "sh", "-c", script])
    expect(result.returncode == 0, "candump and LCM must work inside the guest", result)
    lines = result.stdout.splitlines()
    expected_cpus = "1" if KERNEL == "uml" else "2"
    expect(lines[0] == expected_cpus, f"the {KERNEL} guest must have {expected_cpus} CPU(s)", result)
    expect(lines[1].endswith("-amd64") == (KERNEL == "qemu"), f"not the {KERNEL} guest's kernel", result)
    expect(any(line.startswith("passed: vcan0 123#DEADBEEF") for line in lines), "the CAN frame test", result)
    expect(any(line.startswith("passed: ") and "udpm://" in line for line in lines), "the LCM test", result)


def case_fetch(sandbox: str) -> None:
    """Two first runs at once on an empty cache: one downloads and tests the kernel, the other waits for it and
    uses it; a later run boots from the cache without network access (checked where a network namespace can be
    made). Needs the Debian mirror of the system's apt sources; only sid is fetched, to keep it short."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, TANK_UML_CACHE=cache, TANK_UML_SUITES=os.environ.get("TANK_UML_SUITES", "sid"))
        args = [sandbox, "--mode", "uml", "--", "sh", "-c", "ip -o link show dev vcan0"]
        runs = [
            subprocess.Popen(
                args, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
            )
            for _ in range(2)
        ]
        outputs = [run.communicate(timeout=RUN_LIMIT_S) for run in runs]
        for run, (stdout, stderr) in zip(runs, outputs, strict=True):
            expect(
                run.returncode == 0 and "vcan0" in stdout,
                f"a first run must succeed: status {run.returncode}\nstdout: {stdout!r}\nstderr: {stderr!r}",
            )
        waited = sum("waiting for another vcan-sandbox" in stderr for _, stderr in outputs)
        fetched = sum("fetching Debian's user-mode-linux" in stderr for _, stderr in outputs)
        expect(fetched == 1, f"exactly one run must fetch the kernel, {fetched} did: {outputs!r}")
        expect(waited <= 1, f"at most one run may wait for the other: {outputs!r}")
        with open(os.path.join(cache, "current"), encoding="utf-8") as current:
            entry = os.path.join(cache, "kernels", current.read().strip())
        expect(os.access(os.path.join(entry, "linux"), os.X_OK), f"the cache must hold the kernel in {entry}")
        expect(not [name for name in os.listdir(cache) if name.startswith("tmp.")], "temporary folders are left")
        offline = subprocess.run(["unshare", "--net", "true"], capture_output=True, check=False).returncode == 0
        command = ["unshare", "--net", *args] if offline else args
        result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=RUN_LIMIT_S, check=False)
        expect(result.returncode == 0, "a run from the filled cache must succeed (without network)", result)
        expect("fetching" not in result.stderr, "a run from the filled cache must not fetch", result)


def cached_kernel(sandbox: str) -> str:
    """Returns the cached UML kernel's executable, booting the sandbox once first to fill the cache."""
    result = run(sandbox, ["--quiet", "--mode", "uml", "--", "true"])
    expect(result.returncode == 0, "the sandbox must boot in UML mode", result)
    cache = os.environ.get("TANK_UML_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "tankhil", "uml"
    )
    with open(os.path.join(cache, "current"), encoding="utf-8") as current:
        return os.path.join(cache, "kernels", current.read().strip(), "linux")


def case_setup_failure(sandbox: str) -> None:
    """A CAN module the guest kernel rejects: status 125 and insmod's own words, CMD not started."""
    if KERNEL == "qemu":
        with tempfile.TemporaryDirectory() as cache:
            env = fake_qemu_cache(cache, os.path.join("modules", "net", "can", "can.ko"))
            result = run(sandbox, ["--mode", "guest", "--", "echo", "CMD ran"], env=env)
        expect(result.returncode == EXIT_SANDBOX, "a failed vcan0 setup must give exit status 125", result)
        expect(
            "setting up vcan0 inside the guest failed" in result.stderr and "Invalid module format" in result.stderr,
            "the setup failure and insmod's reason must be reported",
            result,
        )
        expect("CMD ran" not in result.stdout, "CMD must not run without vcan0", result)
        return
    with tempfile.TemporaryDirectory() as modules:
        os.makedirs(os.path.join(modules, "kernel", "net", "can"))
        with open(os.path.join(modules, "kernel", "net", "can", "can.ko"), "w", encoding="utf-8") as module:
            module.write("not an ELF module\n")
        env = dict(os.environ, TANK_UML_KERNEL=cached_kernel(sandbox), TANK_UML_MODULES=modules)
        result = run(sandbox, ["--mode", "uml", "--", "echo", "CMD ran"], env=env)
    expect(result.returncode == EXIT_SANDBOX, "a failed vcan0 setup must give exit status 125", result)
    expect(
        "setting up vcan0 inside the guest failed" in result.stderr and "Invalid module format" in result.stderr,
        "the setup failure and insmod's reason must be reported",
        result,
    )
    expect("CMD ran" not in result.stdout, "CMD must not run without vcan0", result)


CASES: dict[str, Callable[[str], None]] = {
    "false": case_false,
    "exit7": case_exit7,
    "signal": case_signal,
    "timeout": case_timeout,
    "timeout_sigterm": case_timeout_sigterm,
    "own_124": case_own_124,
    "output": case_output,
    "streaming": case_streaming,
    "dev_stdout": case_dev_stdout,
    "daemon": case_daemon,
    "cwd_env": case_cwd_env,
    "stdin_closed": case_stdin_closed,
    "mode_line": case_mode_line,
    "bad_usage": case_bad_usage,
    "boot_failure": case_boot_failure,
    "setup_failure": case_setup_failure,
    "nested": case_nested,
    "native": case_native,
    "fetch": case_fetch,
    "qemu_fetch": case_qemu_fetch,
    "guest": case_guest,
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--kernel", choices=("uml", "qemu"), default="uml", help="the guest to test")
    parser.add_argument("sandbox", help="path of scripts/vcan-sandbox")
    parser.add_argument("case", choices=sorted(CASES), help="which check to run")
    args = parser.parse_args()
    global KERNEL, sandbox_path
    KERNEL = args.kernel
    KERNEL_ARGS[:] = ["--kernel", args.kernel]
    sandbox_path = args.sandbox
    try:
        CASES[args.case](args.sandbox)
    except CaseFailed as failure:
        print(f"FAILED {args.case}: {failure}", file=sys.stderr)
        return 1
    print(f"passed {args.case}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
