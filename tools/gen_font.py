#!/usr/bin/env python3
"""Generate src/font5x7.c, the 5x7 display font, from the ASCII-art glyphs below.

Each glyph is 7 rows of 5 characters ('#' = pixel on, '.' = off), drawn for this project.
The output stores every glyph as 5 column bytes, bit 0 = top row, which is the SSD1306 page
byte layout (HARDWARE.md 4.4), so a glyph column at scale 1 is one shift away from the page.

Codes 32..126 are printable ASCII; code 127 (DEL, never printed) holds the degree sign.

    tools/gen_font.py                      writes src/font5x7.c
    tools/gen_font.py --check              exits 1 if src/font5x7.c is not up to date
    tools/gen_font.py --png OUT --pbm IN   converts a 1-bit frame (PBM P1/P4, e.g. the one
                                           test_gfx writes when GFX_FRAME_PBM is set) to an
                                           enlarged PNG, with the standard library only
"""
import argparse
import os
import struct
import sys
import zlib

FIRST = 32
LAST = 127
W = 5
H = 7

# One entry per code, FIRST..LAST in order: (code, 7 rows).
GLYPHS = [
    (' ', [".....", ".....", ".....", ".....", ".....", ".....", "....."]),
    ('!', ["..#..", "..#..", "..#..", "..#..", "..#..", ".....", "..#.."]),
    ('"', [".#.#.", ".#.#.", ".....", ".....", ".....", ".....", "....."]),
    ('#', [".#.#.", ".#.#.", "#####", ".#.#.", "#####", ".#.#.", ".#.#."]),
    ('$', ["..#..", ".####", "#.#..", ".###.", "..#.#", "####.", "..#.."]),
    ('%', ["##...", "##..#", "...#.", "..#..", ".#...", "#..##", "...##"]),
    ('&', [".##..", "#..#.", "#.#..", ".#...", "#.#.#", "#..#.", ".##.#"]),
    ("'", ["..#..", "..#..", ".....", ".....", ".....", ".....", "....."]),
    ('(', ["...#.", "..#..", ".#...", ".#...", ".#...", "..#..", "...#."]),
    (')', [".#...", "..#..", "...#.", "...#.", "...#.", "..#..", ".#..."]),
    ('*', [".....", "..#..", "#.#.#", ".###.", "#.#.#", "..#..", "....."]),
    ('+', [".....", "..#..", "..#..", "#####", "..#..", "..#..", "....."]),
    (',', [".....", ".....", ".....", ".....", "..#..", "..#..", ".#..."]),
    ('-', [".....", ".....", ".....", "#####", ".....", ".....", "....."]),
    ('.', [".....", ".....", ".....", ".....", ".....", ".##..", ".##.."]),
    ('/', [".....", "....#", "...#.", "..#..", ".#...", "#....", "....."]),
    ('0', [".###.", "#...#", "#..##", "#.#.#", "##..#", "#...#", ".###."]),
    ('1', ["..#..", ".##..", "..#..", "..#..", "..#..", "..#..", ".###."]),
    ('2', [".###.", "#...#", "....#", "...#.", "..#..", ".#...", "#####"]),
    ('3', [".###.", "#...#", "....#", "..##.", "....#", "#...#", ".###."]),
    ('4', ["...#.", "..##.", ".#.#.", "#..#.", "#####", "...#.", "...#."]),
    ('5', ["#####", "#....", "####.", "....#", "....#", "#...#", ".###."]),
    ('6', ["..##.", ".#...", "#....", "####.", "#...#", "#...#", ".###."]),
    ('7', ["#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#..."]),
    ('8', [".###.", "#...#", "#...#", ".###.", "#...#", "#...#", ".###."]),
    ('9', [".###.", "#...#", "#...#", ".####", "....#", "...#.", ".##.."]),
    (':', [".....", ".##..", ".##..", ".....", ".##..", ".##..", "....."]),
    (';', [".....", ".##..", ".##..", ".....", ".##..", "..#..", ".#..."]),
    ('<', ["...#.", "..#..", ".#...", "#....", ".#...", "..#..", "...#."]),
    ('=', [".....", ".....", "#####", ".....", "#####", ".....", "....."]),
    ('>', [".#...", "..#..", "...#.", "....#", "...#.", "..#..", ".#..."]),
    ('?', [".###.", "#...#", "....#", "...#.", "..#..", ".....", "..#.."]),
    ('@', [".###.", "#...#", "#.###", "#.#.#", "#.###", "#....", ".###."]),
    ('A', [".###.", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"]),
    ('B', ["####.", "#...#", "#...#", "####.", "#...#", "#...#", "####."]),
    ('C', [".###.", "#...#", "#....", "#....", "#....", "#...#", ".###."]),
    ('D', ["###..", "#..#.", "#...#", "#...#", "#...#", "#..#.", "###.."]),
    ('E', ["#####", "#....", "#....", "####.", "#....", "#....", "#####"]),
    ('F', ["#####", "#....", "#....", "####.", "#....", "#....", "#...."]),
    ('G', [".###.", "#...#", "#....", "#.###", "#...#", "#...#", ".####"]),
    ('H', ["#...#", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"]),
    ('I', [".###.", "..#..", "..#..", "..#..", "..#..", "..#..", ".###."]),
    ('J', ["..###", "...#.", "...#.", "...#.", "...#.", "#..#.", ".##.."]),
    ('K', ["#...#", "#..#.", "#.#..", "##...", "#.#..", "#..#.", "#...#"]),
    ('L', ["#....", "#....", "#....", "#....", "#....", "#....", "#####"]),
    ('M', ["#...#", "##.##", "#.#.#", "#.#.#", "#...#", "#...#", "#...#"]),
    ('N', ["#...#", "#...#", "##..#", "#.#.#", "#..##", "#...#", "#...#"]),
    ('O', [".###.", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."]),
    ('P', ["####.", "#...#", "#...#", "####.", "#....", "#....", "#...."]),
    ('Q', [".###.", "#...#", "#...#", "#...#", "#.#.#", "#..#.", ".##.#"]),
    ('R', ["####.", "#...#", "#...#", "####.", "#.#..", "#..#.", "#...#"]),
    ('S', [".####", "#....", "#....", ".###.", "....#", "....#", "####."]),
    ('T', ["#####", "..#..", "..#..", "..#..", "..#..", "..#..", "..#.."]),
    ('U', ["#...#", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."]),
    ('V', ["#...#", "#...#", "#...#", "#...#", "#...#", ".#.#.", "..#.."]),
    ('W', ["#...#", "#...#", "#...#", "#.#.#", "#.#.#", "#.#.#", ".#.#."]),
    ('X', ["#...#", "#...#", ".#.#.", "..#..", ".#.#.", "#...#", "#...#"]),
    ('Y', ["#...#", "#...#", ".#.#.", "..#..", "..#..", "..#..", "..#.."]),
    ('Z', ["#####", "....#", "...#.", "..#..", ".#...", "#....", "#####"]),
    ('[', [".###.", ".#...", ".#...", ".#...", ".#...", ".#...", ".###."]),
    ('\\', [".....", "#....", ".#...", "..#..", "...#.", "....#", "....."]),
    (']', [".###.", "...#.", "...#.", "...#.", "...#.", "...#.", ".###."]),
    ('^', ["..#..", ".#.#.", "#...#", ".....", ".....", ".....", "....."]),
    ('_', [".....", ".....", ".....", ".....", ".....", ".....", "#####"]),
    ('`', [".#...", "..#..", ".....", ".....", ".....", ".....", "....."]),
    # Lowercase: x-height rows 2..6; ascenders reach row 0. With no row below the baseline,
    # g j p q y sit their bowl on rows 2..4 and use rows 5..6 for the descender.
    ('a', [".....", ".....", ".###.", "....#", ".####", "#...#", ".####"]),
    ('b', ["#....", "#....", "#.##.", "##..#", "#...#", "#...#", "####."]),
    ('c', [".....", ".....", ".###.", "#....", "#....", "#...#", ".###."]),
    ('d', ["....#", "....#", ".##.#", "#..##", "#...#", "#...#", ".####"]),
    ('e', [".....", ".....", ".###.", "#...#", "#####", "#....", ".###."]),
    ('f', ["..##.", ".#..#", ".#...", "###..", ".#...", ".#...", ".#..."]),
    ('g', [".....", ".....", ".####", "#...#", ".####", "....#", ".###."]),
    ('h', ["#....", "#....", "#.##.", "##..#", "#...#", "#...#", "#...#"]),
    ('i', ["..#..", ".....", ".##..", "..#..", "..#..", "..#..", ".###."]),
    ('j', ["...#.", ".....", "..##.", "...#.", "...#.", "#..#.", ".##.."]),
    ('k', ["#....", "#....", "#..#.", "#.#..", "##...", "#.#..", "#..#."]),
    ('l', [".##..", "..#..", "..#..", "..#..", "..#..", "..#..", "...##"]),  # not '1' or '|'
    ('m', [".....", ".....", "##.#.", "#.#.#", "#.#.#", "#...#", "#...#"]),
    ('n', [".....", ".....", "#.##.", "##..#", "#...#", "#...#", "#...#"]),
    ('o', [".....", ".....", ".###.", "#...#", "#...#", "#...#", ".###."]),
    ('p', [".....", ".....", "####.", "#...#", "####.", "#....", "#...."]),
    ('q', [".....", ".....", ".####", "#...#", ".####", "....#", "....#"]),
    ('r', [".....", ".....", "#.##.", "##..#", "#....", "#....", "#...."]),
    ('s', [".....", ".....", ".####", "#....", ".###.", "....#", "####."]),
    ('t', [".#...", ".#...", "###..", ".#...", ".#...", ".#..#", "..##."]),
    ('u', [".....", ".....", "#...#", "#...#", "#...#", "#..##", ".##.#"]),
    ('v', [".....", ".....", "#...#", "#...#", "#...#", ".#.#.", "..#.."]),
    ('w', [".....", ".....", "#...#", "#...#", "#.#.#", "#.#.#", ".#.#."]),
    ('x', [".....", ".....", "#...#", ".#.#.", "..#..", ".#.#.", "#...#"]),
    ('y', [".....", ".....", "#...#", "#...#", ".####", "....#", ".###."]),
    ('z', [".....", ".....", "#####", "...#.", "..#..", ".#...", "#####"]),
    ('{', ["...#.", "..#..", "..#..", ".#...", "..#..", "..#..", "...#."]),
    ('|', ["..#..", "..#..", "..#..", "..#..", "..#..", "..#..", "..#.."]),
    ('}', [".#...", "..#..", "..#..", "...#.", "..#..", "..#..", ".#..."]),
    ('~', [".....", ".....", ".#...", "#.#.#", "...#.", ".....", "....."]),
    ('\x7f', [".##..", "#..#.", "#..#.", ".##..", ".....", ".....", "....."]),  # degree sign
]


def check_glyphs():
    """Fail loudly on a malformed table: wrong order, size or characters, or a duplicate."""
    if len(GLYPHS) != LAST - FIRST + 1:
        sys.exit("gen_font: %d glyphs, expected %d" % (len(GLYPHS), LAST - FIRST + 1))
    seen = {}
    for i, (ch, rows) in enumerate(GLYPHS):
        if ord(ch) != FIRST + i:
            sys.exit("gen_font: glyph %d is %r, expected code %d" % (i, ch, FIRST + i))
        if len(rows) != H or any(len(r) != W or set(r) - set(".#") for r in rows):
            sys.exit("gen_font: glyph %r is not %d rows of %d '.'/'#'" % (ch, H, W))
        key = tuple(rows)
        if key in seen:
            sys.exit("gen_font: glyphs %r and %r are identical" % (seen[key], ch))
        seen[key] = ch


def columns(rows):
    """The glyph's 5 column bytes, bit r = row r (bit 0 = top)."""
    out = []
    for c in range(W):
        b = 0
        for r in range(H):
            if rows[r][c] == '#':
                b |= 1 << r
        out.append(b)
    return out


def label(ch):
    if ch == '\x7f':
        return "0x7F degree sign"
    if ch == '\\':
        return "'\\\\'"
    return "'%s'" % ch


def render_c():
    lines = [
        "/**",
        " * @file font5x7.c",
        " * @brief The 5x7 display font, codes 32..127 (127 = degree sign), 5 column bytes per",
        " * glyph, bit 0 = top row. GENERATED by tools/gen_font.py from its ASCII-art glyphs:",
        " * edit the script, not this file.",
        " */",
        '#include "gfx.h"',
        "",
        "const uint8_t gfx_font5x7[GFX_FONT_GLYPHS * GFX_FONT_W] PROGMEM = {",
    ]
    for ch, rows in GLYPHS:
        cols = ", ".join("0x%02X" % b for b in columns(rows))
        lines.append("    %s,  /* %3d %s */" % (cols, ord(ch), label(ch)))
    lines.append("};")
    return "\n".join(lines) + "\n"


def read_pbm(path):
    """A PBM (P1 ASCII or P4 binary) as (width, height, rows of 0/1)."""
    with open(path, "rb") as f:
        data = f.read()
    tokens = []
    pos = 0
    while len(tokens) < 3:
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            while data[pos:pos + 1] not in (b"\n", b""):
                pos += 1
            continue
        start = pos
        while pos < len(data) and not data[pos:pos + 1].isspace():
            pos += 1
        tokens.append(data[start:pos])
    magic, w, h = tokens[0], int(tokens[1]), int(tokens[2])
    if magic == b"P4":
        pos += 1
        stride = (w + 7) // 8
        rows = []
        for y in range(h):
            line = data[pos + y * stride:pos + (y + 1) * stride]
            rows.append([(line[x // 8] >> (7 - x % 8)) & 1 for x in range(w)])
        return w, h, rows
    if magic == b"P1":
        bits = [int(c) for c in data[pos:].decode("ascii") if c in "01"]
        return w, h, [bits[y * w:(y + 1) * w] for y in range(h)]
    sys.exit("gen_font: %s is not a PBM (P1/P4)" % path)


def write_png(path, w, h, rows, zoom):
    """Grey OLED-like PNG: lit pixels white on dark blue-grey, each pixel zoom x zoom with a
    one-pixel gap so single dots stay visible. Standard library only (zlib + struct)."""
    on, off, gap = (235, 245, 255), (20, 24, 32), (8, 10, 14)
    W2, H2 = w * zoom, h * zoom
    raw = bytearray()
    for y in range(H2):
        raw.append(0)  # filter type 0 (None)
        src = rows[y // zoom]
        for x in range(W2):
            if zoom > 2 and (x % zoom == zoom - 1 or y % zoom == zoom - 1):
                raw.extend(gap)
            else:
                raw.extend(on if src[x // zoom] else off)

    def chunk(tag, payload):
        body = tag + payload
        return struct.pack(">I", len(payload)) + body + struct.pack(">I", zlib.crc32(body))

    png = b"\x89PNG\r\n\x1a\n"
    png += chunk(b"IHDR", struct.pack(">IIBBBBB", W2, H2, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(bytes(raw), 9))
    png += chunk(b"IEND", b"")
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "wb") as f:
        f.write(png)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "src",
                                                   "font5x7.c"))
    ap.add_argument("--check", action="store_true", help="compare, do not write")
    ap.add_argument("--png", help="write this PNG from --pbm instead of generating the font")
    ap.add_argument("--pbm", help="1-bit frame to convert (with --png)")
    ap.add_argument("--zoom", type=int, default=4)
    args = ap.parse_args()

    if args.png:
        if not args.pbm:
            sys.exit("gen_font: --png needs --pbm")
        w, h, rows = read_pbm(args.pbm)
        write_png(args.png, w, h, rows, args.zoom)
        return 0

    check_glyphs()
    text = render_c()
    if args.check:
        with open(args.out) as f:
            if f.read() != text:
                print("gen_font: %s is out of date; run tools/gen_font.py" % args.out)
                return 1
        return 0
    with open(args.out, "w") as f:
        f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
