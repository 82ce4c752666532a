#!/usr/bin/env python3
"""The call chain of the deepest stack moment, from a MARG_SIM_SP_TRACE file of the simulator.

usage: stack_chain.py TRACE firmware.elf

The trace (sim/sim_board.c) holds the lowest stack pointer seen, the PC and cycle of that moment
and the live stack above it (SP+1 .. RAMEND). Return addresses are found in it as the 2-byte words
(high byte first, as CALL pushes them) that point just behind a call instruction of the ELF; each
is printed with the function it returns into and the stack in use at that level (bytes from the
top of the SRAM), deepest first. Only a chain is kept: each return address must lie in the
function (or one it jumps on to, a tail call) that the call behind the outer one went to, which
drops old return addresses left in locals and saved registers. An interrupt's return address
(the interrupted instruction) is not behind a call and is not listed; the PC of the deepest
moment is.
"""
import re
import struct
import subprocess
import sys

RAMEND = 0x8FF


def functions(elf):
    """(start, size, name) of the text symbols, sorted."""
    out = subprocess.run(["avr-nm", "-S", "-n", "--defined-only", elf], capture_output=True,
                         text=True, check=True).stdout
    syms = []
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "tTwW" and int(parts[0], 16) < 0x8000:
            syms.append((int(parts[0], 16), int(parts[1], 16), parts[3]))
    return syms


def code(elf):
    """The calls, their return address (behind the call) -> the address called (None: icall),
    and the jumps, (address of the jump, address jumped to)."""
    out = subprocess.run(["avr-objdump", "-d", elf], capture_output=True, text=True,
                         check=True).stdout
    insn = re.compile(r"^\s*([0-9a-f]+):\s+((?:[0-9a-f]{2} )+)\s*(\S+)(.*)")
    calls, jumps = {}, []
    for line in out.splitlines():
        m = insn.match(line)
        if not m:
            continue
        addr = int(m.group(1), 16)
        size = len(m.group(2).split())
        target = re.search(r";\s*0x([0-9a-f]+)", m.group(4))
        target = int(target.group(1), 16) if target else None
        if m.group(3) in ("call", "rcall", "icall", "eicall"):
            calls[addr + size] = target
        elif m.group(3) in ("jmp", "rjmp") and target is not None:
            jumps.append((addr, target))
    return calls, jumps


def function_at(syms, addr):
    """(start, end) of the function holding addr, or None."""
    for start, size, _ in syms:
        if start <= addr < start + size:
            return (start, start + size)
    return None


def reached(syms, jumps, target):
    """The functions a call to target may be running in: target's own and those it jumps to
    (tail calls), transitively."""
    first = function_at(syms, target)
    if first is None:
        return None
    seen, todo = {first}, [first]
    while todo:
        lo, hi = todo.pop()
        for at, to in jumps:
            if lo <= at < hi and not lo <= to < hi:
                f = function_at(syms, to)
                if f is not None and f not in seen:
                    seen.add(f)
                    todo.append(f)
    return seen


def name_of(syms, addr):
    best = None
    for start, size, name in syms:
        if start <= addr < start + max(size, 1):
            return "%s+0x%x" % (name, addr - start)
        if start <= addr:
            best = (start, name)
    return "%s+0x%x" % (best[1], addr - best[0]) if best else "0x%x" % addr


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    trace, elf = sys.argv[1], sys.argv[2]
    data = open(trace, "rb").read()
    sp, pc, cycle = struct.unpack_from("<HIQ", data, 0)
    live = data[14:]
    syms = functions(elf)
    calls, jumps = code(elf)
    print("deepest: SP 0x%03x, %d bytes in use, at cycle %d (%.6f s), PC %s"
          % (sp, RAMEND - sp, cycle, cycle / 16e6, name_of(syms, pc)))
    # candidates: words that are the return address of some call, outermost (top of SRAM) first
    found = []
    for i in range(len(live) - 1):
        addr = 2 * ((live[i] << 8) | live[i + 1])
        if addr in calls:
            found.append((RAMEND - (sp + 1 + i) + 1, addr))
    # a chain: each return address lies in the function that the call behind the previous
    # (outer) one went to; other words are left-overs in locals and saved registers
    chain = []
    inside = None
    last_pos = RAMEND + 1
    for used, addr in reversed(found):
        pos = RAMEND + 1 - used
        if pos > last_pos - 2:
            continue   # overlaps the previous return address
        if inside is not None and not any(lo <= addr < hi for lo, hi in inside):
            continue
        chain.append((used, addr))
        last_pos = pos
        target = calls[addr]
        inside = reached(syms, jumps, target) if target is not None else None
    for used, addr in reversed(chain):
        print("  %4d bytes  returns into %s" % (used, name_of(syms, addr)))

if __name__ == "__main__":
    main()
