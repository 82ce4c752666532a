#!/bin/sh
# Make sure the Debian packages a target needs are installed: as root install them, otherwise
# print the exact apt-get line and stop.  usage: deps.sh build|sim|fuzz
set -eu
case "${1:-sim}" in
    build) pkgs="gcc-avr avr-libc binutils-avr libsimavr-dev make gcc" ;;
    sim)   pkgs="gcc-avr avr-libc binutils-avr make gcc simavr libsimavr-dev libsimavrparts1 libpng-dev libelf1 python3 python3-numpy python3-matplotlib" ;;
    fuzz)  pkgs="clang" ;;
    *) echo "deps.sh: unknown set '$1'" >&2; exit 2 ;;
esac
# DEPS_EXTRA adds packages (the build tests use it to check the not-root message)
pkgs="$pkgs ${DEPS_EXTRA:-}"
missing=""
for p in $pkgs; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
[ -z "$missing" ] && exit 0
if [ "$(id -u)" = 0 ]; then
    echo "installing:$missing"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq && apt-get install -y -qq $missing >/dev/null
else
    echo "missing Debian packages. Install them with:" >&2
    echo "  sudo apt-get install -y$missing" >&2
    exit 1
fi
