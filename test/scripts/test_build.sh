#!/bin/sh
# Build-system checks: the size gate, the flash command, the dependency check, sanitizers.
# Prints one PASS/FAIL line per check.  usage: test_build.sh firmware.elf host_dir
elf=$1; host_dir=$2
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

check() {  # name, then a command that must succeed
    name=$1; shift
    if "$@" > "$tmp/out" 2>&1; then echo "PASS $name"; else echo "FAIL $name"; sed 's/^/  /' "$tmp/out"; fi
}

size_passes_real_limits() { tools/size_check.sh "$elf" 32256 1536; }
size_fails_over_flash() { ! tools/size_check.sh "$elf" 1000 1536 && grep -q "flash over" "$tmp/out"; }
size_fails_over_ram() { ! tools/size_check.sh "$elf" 32256 100 2>"$tmp/err" && grep -q "static RAM over" "$tmp/err"; }
flash_uses_avrdude_arduino_115200() {
    make -s -n flash PORT=/dev/ttyTEST 2>/dev/null | grep -q -- \
        "avrdude -c arduino -p m328p -b 115200 -P /dev/ttyTEST -D -U flash:w:build/avr/marg.hex:i"
}
deps_prints_apt_line_when_not_root() {
    # a package that is surely missing, checked as an unprivileged user
    # (the script is fed on stdin so the user needs no access to the checkout)
    out=$(setpriv --reuid=65534 --regid=65534 --clear-groups env DEPS_EXTRA=marg-no-such-package \
        sh -s build < tools/deps.sh 2>&1) && return 1
    echo "$out" | grep -q "apt-get install -y marg-no-such-package"
}
host_tests_have_sanitizers() {
    for t in "$host_dir"/test_*; do
        nm "$t" 2>/dev/null | grep -q __asan_init || return 1
        nm "$t" 2>/dev/null | grep -q __ubsan_handle || return 1
    done
}

check test_build_size_within_uno_limits size_passes_real_limits
check test_build_size_gate_fails_over_flash size_fails_over_flash
check test_build_size_gate_fails_over_ram size_fails_over_ram
check test_build_flash_command flash_uses_avrdude_arduino_115200
check test_build_deps_prints_apt_line_when_not_root deps_prints_apt_line_when_not_root
check test_build_host_tests_have_asan_and_ubsan host_tests_have_sanitizers
