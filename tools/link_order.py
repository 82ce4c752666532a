#!/usr/bin/env python3
"""Order the firmware's functions in flash so that most calls and jumps reach their target
with the 2-byte relative forms.

Why: on the ATmega328P a `call`/`jmp` is 4 bytes and an `rcall`/`rjmp` 2, and the linker's
relaxation (-mrelax) shortens one only when its target lies within -4096..+4094 bytes. With
the functions in the order the compiler happens to emit them, about 500 calls and jumps stay
long. Placing callers near their callees (the printing helpers, the float library, the float
stack machine among the many functions that use them) shortens most of them: the same code,
fewer bytes.

How: a first link (with -ffunction-sections and a map) gives every function's input section,
its size and, from the disassembly, every call and jump between sections with its offset. A
deterministic local search (simulated annealing from the first link's order in
tools/link_order_search.c, four runs with fixed seeds, the best kept) then looks for an order
with the fewest displacements out of reach, and this writes the linker's own default script
(the first link's --verbose output) with that order inserted where the script places the
code. A second link with it gives the image. Sections this does not list (a name that
changed) still land where the default script puts them: the order can only cost optimality,
never correctness.

usage: link_order.py MAP ELF DEFAULT_SCRIPT OUT_SCRIPT
       (DEFAULT_SCRIPT: the script itself or the output of ld --verbose)
       [--objdump PROG] [--iterations N] [--search PROG]
       (PROG of --search: tools/link_order_search.c built, which does the search)
"""
import bisect
import re
import subprocess
import sys

REACH_BACK = -4096   # rcall/rjmp: PC + 1 + k words, k in -2048..2047, from the next word
REACH_FWD = 4094

SEEDS = (20261213, 1, 2, 3)

# Input sections the default script places itself, before or after the code.
FIXED = re.compile(r"^\.(vectors|progmem|trampolines|jumptables|lowtext|ctors|dtors|init\d|fini\d)")


def parse_map(path):
    """The input sections of the .text output section: (name, file, address, size)."""
    units = []
    in_text = False
    pending = None
    with open(path) as f:
        for line in f:
            if line.startswith(".text "):
                in_text = True
                continue
            if in_text and re.match(r"^\.\w", line):
                break
            if not in_text:
                continue
            m = re.match(r"^ (\.\S+)\s*$", line)
            if m:
                pending = m.group(1)
                continue
            m = re.match(r"^ (\.\S+)\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S.*)$", line)
            if m:
                name, addr, size, obj = m.group(1), int(m.group(2), 16), int(m.group(3), 16), m.group(4)
            else:
                m = re.match(r"^\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S.*)$", line)
                if not (m and pending):
                    pending = None
                    continue
                name, addr, size, obj = pending, int(m.group(1), 16), int(m.group(2), 16), m.group(3)
            pending = None
            if size > 0:
                units.append((name, obj.strip(), addr, size))
    return units


def pattern(name, obj):
    """The linker-script pattern that selects exactly this input section."""
    m = re.search(r"([^/]+\.a)\(([^)]+)\)$", obj)
    if m:
        return "*%s:%s(%s)" % (m.group(1), m.group(2), name)
    return "*(%s)" % name   # a compiler output: names are unique across its partitions


def branches(elf, objdump):
    """(address, target, size) of every call, jmp, rcall and rjmp in .text."""
    out = subprocess.run([objdump, "-d", "-j", ".text", elf], check=True,
                         capture_output=True, text=True).stdout
    found = []
    rx = re.compile(r"^\s*([0-9a-f]+):\s+((?:[0-9a-f]{2} )+)\s*(r?call|r?jmp)\s+\S+\s*;\s*0x([0-9a-f]+)")
    for line in out.splitlines():
        m = rx.match(line)
        if m:
            found.append((int(m.group(1), 16), int(m.group(4), 16), len(m.group(2).split())))
    return found


def main(argv):
    args = argv[1:]
    opts = {"--objdump": "avr-objdump", "--iterations": "3000000",
            "--search": "build/host/link_order_search"}
    for k in list(opts):
        if k in args:
            i = args.index(k)
            opts[k] = args[i + 1]
            del args[i:i + 2]
    objdump, search = opts["--objdump"], opts["--search"]
    iterations = int(opts["--iterations"])
    if len(args) != 4:
        sys.stderr.write(__doc__.split("usage: ")[1])
        return 2
    map_path, elf, base_script, out_script = args

    units = sorted(parse_map(map_path), key=lambda u: u[2])
    if not units:
        sys.stderr.write("link_order: no .text input sections in %s\n" % map_path)
        return 1
    starts = [u[2] for u in units]
    movable = [i for i, u in enumerate(units) if not FIXED.match(u[0])]
    # sections of one name (a pattern selects them together) move as one
    groups = {}
    for i in movable:
        groups.setdefault(pattern(units[i][0], units[i][1]), []).append(i)
    keys = sorted(groups, key=lambda k: units[groups[k][0]][2])
    size = [sum(units[i][3] for i in groups[k]) for k in keys]
    group_of = {}
    offset_in = {}
    for g, k in enumerate(keys):
        o = 0
        for i in groups[k]:
            group_of[i] = g
            offset_in[i] = o
            o += units[i][3]
    base = min(units[i][2] for i in movable)

    def locate(addr):
        i = bisect.bisect_right(starts, addr) - 1
        if i < 0 or addr >= units[i][2] + units[i][3]:
            return None
        return i

    # edges: (source group or -1, source offset / fixed address, target group or -1, ...)
    edges = []
    for addr, target, _ in branches(elf, objdump):
        s, t = locate(addr), locate(target)
        if s is None or t is None or s == t:
            continue
        gs, gt = group_of.get(s, -1), group_of.get(t, -1)
        if gs == gt and gs >= 0:
            continue
        so = (offset_in[s] + addr - units[s][2]) if gs >= 0 else addr
        to = (offset_in[t] + target - units[t][2]) if gt >= 0 else target
        if gs < 0 and (gt < 0 or units[s][0] == ".vectors"):
            continue   # the vector table's jumps keep their size
        edges.append((gs, so, gt, to))

    n = len(keys)

    # fixed ends as group n, at address 0
    size.append(0)
    e_s = [gs if gs >= 0 else n for gs, _, _, _ in edges]
    e_t = [gt if gt >= 0 else n for _, _, gt, _ in edges]
    e_d = [to - so - 2 for _, so, _, to in edges]   # displacement = pos[t] - pos[s] + e_d
    # a few independent searches (seeds), run at once; the best order wins (the first on a tie)
    runs = []
    for seed in SEEDS:
        problem = ["%d %d %d %d" % (n, iterations, seed, base), " ".join(map(str, size[:n])),
                   str(len(edges))]
        problem += ["%d %d %d" % e for e in zip(e_s, e_t, e_d)]
        proc = subprocess.Popen([search], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        proc.stdin.write("\n".join(problem) + "\n")
        proc.stdin.close()
        runs.append(proc)
    best = None
    for proc in runs:
        out, err = proc.stdout.read().split(), proc.stderr.read()
        if proc.wait() != 0:
            sys.stderr.write(err)
            return 1
        if best is None or int(out[n + 1]) < best:
            best_order = [int(x) for x in out[:n]]
            first, best = int(out[n]), int(out[n + 1])
    if sorted(best_order) != list(range(n)):
        sys.stderr.write("link_order: the search returned no order of the sections\n")
        return 1

    with open(base_script) as f:
        script = f.read()
    # the script inside ld's --verbose output, or a plain script
    m = re.search(r"^={20,}\n(.*?)^={20,}", script, re.M | re.S)
    if m:
        script = m.group(1)
    lines = script.split("\n")
    at = [i for i, l in enumerate(lines) if l.strip() == "*(.text)"]
    if len(at) != 1:
        sys.stderr.write("link_order: no single '*(.text)' line in %s\n" % base_script)
        return 1
    indent = lines[at[0]][:len(lines[at[0]]) - len(lines[at[0]].lstrip())]
    lines[at[0]:at[0]] = [indent + keys[g] for g in best_order]
    script = "\n".join(lines)
    with open(out_script, "w") as f:
        f.write(script)
    print("link_order: %d sections, %d calls and jumps between them; out of reach %d -> %d"
          % (n, len(edges), first, best))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
