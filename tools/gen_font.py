#!/usr/bin/env python3
"""Generate src/font5x7.c, the 5x7 display font, from the ASCII-art glyphs below.

Each glyph is 7 rows of 5 characters ('#' = pixel on, '.' = off), drawn for this project.
The output stores every glyph as 5 column bytes, bit 0 = top row, which is the SSD1306 page
byte layout (HARDWARE.md 4.4), so a glyph column at scale 1 is one shift away from the page.

Codes 32..126 are printable ASCII; code 127 (DEL, never printed) holds the degree sign.
GLYPHS designs all 96 codes, but only the characters in STORED (those the firmware's screens
show, and '?') go into src/font5x7.c: gfx_font5x7 holds their glyphs in code order, and
gfx_font_map gives, per group of 8 codes from 32, the glyphs stored before the group and a
mask of the group's stored codes (gfx_glyph_P() in src/gfx.c); any other code draws as '?'.

To add a character (a screen text that uses one not stored yet):
  1. add it to STORED below (its glyph is already in GLYPHS; change the art there if needed),
  2. run tools/gen_font.py, which rewrites src/font5x7.c and prints the stored count,
  3. set GFX_FONT_STORED in include/gfx.h to that count (the script fails until it matches),
  4. add the text to test_gfx_font_holds_every_shown_character in test/test_gfx.c.

    tools/gen_font.py                      writes src/font5x7.c
    tools/gen_font.py --check              exits 1 if src/font5x7.c is not up to date
    tools/gen_font.py --png OUT --pbm IN   converts a 1-bit frame (PBM P1/P4, e.g. the one
                                           test_gfx writes when GFX_FRAME_PBM is set) to an
                                           enlarged PNG, with the standard library only
"""
import argparse
import os
import re
import struct
import sys
import zlib

FIRST = 32
LAST = 127
W = 5
H = 7
GROUP = 8          # codes per gfx_font_map entry
DEGREE = '\x7f'
GFX_H = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "include", "gfx.h")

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

# The characters whose glyphs src/font5x7.c stores: every character of every text the
# firmware's screens show (display.c, compass.c, the IMU and face names, FW_VERSION's digits
# and points) and '?', which every other code draws as. Any order; written in code order.
STORED = (
    " !+-."                         # blank, warning mark, signs and the decimal point
    "0123456789"
    "?"                             # the glyph of every code not stored
    "ACEGILMNOPRSUWY"
    "abcdefghiklmnoprstuvwxyz"
    + DEGREE                        # degree sign (code 127)
)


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


def stored_glyphs():
    """The (code, rows) entries of the STORED characters, in code order; fails loudly on a
    character without a glyph, a duplicate, or a missing '?'."""
    codes = set()
    for ch in STORED:
        if not FIRST <= ord(ch) <= LAST:
            sys.exit("gen_font: STORED has %r, outside codes %d..%d" % (ch, FIRST, LAST))
        if ch in codes:
            sys.exit("gen_font: STORED has %r twice" % ch)
        codes.add(ch)
    if '?' not in codes:
        sys.exit("gen_font: STORED must hold '?', the glyph of every other code")
    return [(ch, rows) for ch, rows in GLYPHS if ch in codes]


def check_gfx_h(count):
    """0 if include/gfx.h's GFX_FONT_STORED (when the header is there) is count, else 1."""
    try:
        with open(GFX_H) as f:
            m = re.search(r"^#define\s+GFX_FONT_STORED\s+(\d+)", f.read(), re.M)
    except OSError:
        return 0
    if m and int(m.group(1)) != count:
        print("gen_font: %d glyphs stored, but include/gfx.h has GFX_FONT_STORED %s; set it"
              " to %d" % (count, m.group(1), count), file=sys.stderr)
        return 1
    return 0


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


def map_comment(chars):
    """The characters of one map group as its comment shows them."""
    text = "".join(ch for ch in chars if ch != DEGREE)
    if DEGREE in chars:
        text += ", degree" if text else "degree"
    text = text or "none"
    if "*/" in text:
        text = text.replace("*/", "* /")
    return text


def render_c(stored):
    lines = [
        "/**",
        " * @file font5x7.c",
        " * @brief The 5x7 display font, 5 column bytes per glyph, bit 0 = top row, from the"
        " ASCII-art",
        " * glyphs of tools/gen_font.py (codes 32..127, 127 = degree sign). Only the glyphs"
        " of the",
        " * characters the firmware's screens show are stored (display.c, compass.c, the IMU"
        " and face",
        " * names, FW_VERSION's digits and points), and '?', which every other code draws as.",
        " * GENERATED by tools/gen_font.py: to show a new character, add it to STORED there and"
        " run it.",
        " */",
        '#include "gfx.h"',
        "",
        "/* Per group of 8 codes from 32: the glyphs stored before it, and which of its codes"
        " have one",
        " * (bit k = code 32 + 8 * group + k). */",
        "const uint8_t gfx_font_map[2u * GFX_FONT_GROUPS] PROGMEM = {",
    ]
    codes = [ord(ch) for ch, _ in stored]
    before = 0
    for first in range(FIRST, LAST + 1, GROUP):
        mask = 0
        chars = []
        for k in range(GROUP):
            if first + k in codes:
                mask |= 1 << k
                chars.append(chr(first + k))
        lines.append("    %2du, 0x%02Xu,   /* %3d..%3d: %s */"
                     % (before, mask, first, first + GROUP - 1, map_comment(chars)))
        before += len(chars)
    lines += [
        "};",
        "",
        "const uint8_t gfx_font5x7[GFX_FONT_STORED * GFX_FONT_W] PROGMEM = {",
    ]
    for ch, rows in stored:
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
    stored = stored_glyphs()
    text = render_c(stored)
    if args.check:
        with open(args.out) as f:
            if f.read() != text:
                print("gen_font: %s is out of date; run tools/gen_font.py" % args.out)
                return 1
        return check_gfx_h(len(stored))
    with open(args.out, "w") as f:
        f.write(text)
    print("gen_font: %d of %d glyphs stored" % (len(stored), len(GLYPHS)))
    return check_gfx_h(len(stored))


if __name__ == "__main__":
    sys.exit(main())
