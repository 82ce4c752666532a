#!/bin/sh
# The computed function order (tools/link_order.py, Makefile): the firmware image holds the same
# functions as the first link in the compiler's order, fewer of its calls and jumps are long
# (call/jmp: 4 bytes), and it is smaller by two bytes each; the search itself finds the known
# best order of a small made-up problem and refuses a malformed one.
# usage: test_link_order.sh firmware.elf host_dir       (one PASS/FAIL line per check)
elf=$1
host=$2
first=$(dirname "$elf")/first.elf
search=$host/link_order_search
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

funcs() {   # the text symbols' names, sorted
    avr-nm --defined-only "$1" | awk '$2 ~ /^[tT]$/ {print $3}' | sort
}
long_branches() {
    avr-objdump -d -j .text "$1" | grep -cP '\t(call|jmp)\t'
}
flash() {
    avr-size -A "$1" | awk '$1==".text"{t=$2} $1==".data"{d=$2} END{print t+d}'
}

name=test_link_order_same_functions_as_the_first_link
funcs "$first" > "$tmp/first"; funcs "$elf" > "$tmp/final"
if [ -s "$tmp/first" ] && cmp -s "$tmp/first" "$tmp/final"; then
    echo "PASS $name ($(wc -l < "$tmp/final") functions)"
else
    echo "FAIL $name"; diff "$tmp/first" "$tmp/final" | head -20 | sed 's/^/  /'
fi

name=test_link_order_shortens_calls_and_jumps
lf=$(long_branches "$first"); le=$(long_branches "$elf")
ff=$(flash "$first"); fe=$(flash "$elf")
# every call or jmp made relative saves 2 bytes; nothing else changes
if [ "$le" -lt "$lf" ] && [ $((ff - fe)) -eq $((2 * (lf - le))) ]; then
    echo "PASS $name (long calls and jumps $lf -> $le, flash $ff -> $fe bytes)"
else
    echo "FAIL $name: long calls and jumps $lf -> $le, flash $ff -> $fe bytes"
fi

# Three sections of 3000 bytes: 0 calls 2 twice and 2 calls 0 once; in the given order (0 1 2)
# those three calls span 6000 bytes, out of reach; 0 next to 2 (either side) puts them in reach.
name=test_link_order_search_finds_the_best_order
printf '3 20000 1 0\n3000 3000 3000\n3\n0 2 0\n0 2 100\n2 0 -2\n' > "$tmp/p"
if "$search" < "$tmp/p" > "$tmp/o" 2>&1 && [ "$(tail -1 "$tmp/o")" = "3 0" ] &&
   [ "$(head -3 "$tmp/o" | tr '\n' ' ')" != "0 1 2 " ]; then
    echo "PASS $name"
else
    echo "FAIL $name"; sed 's/^/  /' "$tmp/o"
fi

name=test_link_order_search_refuses_a_bad_problem
printf '2 10 1 0\n100 100\n1\n0 5 0\n' > "$tmp/bad"   # an edge to a section that is not there
if ! "$search" < "$tmp/bad" > "$tmp/o" 2>&1 && grep -q "bad edge" "$tmp/o"; then
    echo "PASS $name"
else
    echo "FAIL $name"; sed 's/^/  /' "$tmp/o"
fi
