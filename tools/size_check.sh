#!/bin/sh
# Print flash and static RAM use of the firmware ELF and fail when over the limits.
# usage: size_check.sh firmware.elf flash_max sram_max
set -eu
elf=$1; flash_max=$2; sram_max=$3
set -- $(avr-size -A "$elf" | awk '$1==".text"{t=$2} $1==".data"{d=$2} $1==".bss"{b=$2} $1==".noinit"{n=$2}
    END{print t+0, d+0, b+0, n+0}')
text=$1; data=$2; bss=$3; noinit=$4
flash=$((text + data)); sram=$((data + bss + noinit))
echo "flash: $flash of $flash_max bytes (text $text + data $data)"
echo "static RAM: $sram of $sram_max bytes (data $data + bss $bss + noinit $noinit)"
if [ "$flash" -gt "$flash_max" ]; then echo "error: flash over the Uno's $flash_max bytes" >&2; exit 1; fi
if [ "$sram" -gt "$sram_max" ]; then echo "error: static RAM over $sram_max bytes" >&2; exit 1; fi
