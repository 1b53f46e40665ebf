#!/usr/bin/env python3
"""Mean absolute difference between two 96x96 P6 observations, per channel, over the
playfield rows 0..83 and the HUD rows 84..95, the number of playfield pixels more than 40
levels off in some channel (a mean hides a missing object; tests/test_render.c bounds it), and
the share of the playfield's error that sits on edges of B (pixels whose RGB sum differs from a
4-neighbour's by more than 8 levels).

usage: obs_stats.py A.ppm B.ppm [more pairs ...]   prints one line per pair, then the edge
share over all pairs
"""
import sys

import numpy as np


def read_ppm(path):
    """P6 with maxval 255; '#' comments in the header; exactly one whitespace byte after
    maxval (pixel bytes that look like whitespace belong to the image)."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:2] != b"P6":
        raise SystemExit("%s: not a P6 PPM" % path)
    pos, fields = 2, []
    while len(fields) < 3:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            while pos < len(data) and data[pos:pos + 1] != b"\n":
                pos += 1
            continue
        start = pos
        while pos < len(data) and data[pos:pos + 1].isdigit():
            pos += 1
        if start == pos:
            raise SystemExit("%s: malformed PPM header" % path)
        fields.append(int(data[start:pos]))
    w, h, maxval = fields
    if maxval != 255:
        raise SystemExit("%s: maxval %d" % (path, maxval))
    pixels = data[pos + 1:pos + 1 + w * h * 3]
    if len(pixels) != w * h * 3:
        raise SystemExit("%s: truncated (%d of %d pixel bytes)" % (path, len(pixels), w * h * 3))
    return np.frombuffer(pixels, np.uint8).reshape(h, w, 3).astype(np.int32)


def main():
    args = sys.argv[1:]
    if len(args) < 2 or len(args) % 2:
        raise SystemExit(__doc__)
    err_all = err_edges = 0
    for a, b in zip(args[0::2], args[1::2]):
        x, y = read_ppm(a), read_ppm(b)
        d = np.abs(x - y)
        play = d[:84].reshape(-1, 3).mean(axis=0)
        hud = d[84:].reshape(-1, 3).mean(axis=0)
        g = y[:84].sum(axis=2)
        edge = np.zeros(g.shape, bool)
        for dy, dx in ((0, 1), (1, 0), (0, -1), (-1, 0)):
            edge |= np.abs(np.roll(g, (dy, dx), axis=(0, 1)) - g) > 8
        e = d[:84].sum(axis=2)
        err_all += int(e.sum())
        err_edges += int(e[edge].sum())
        far = int((d[:84].max(axis=2) > 40).sum())
        print("%s vs %s: play MAD R %.2f G %.2f B %.2f mean %.2f, %d px > 40 off | hud mean %.2f"
              " | max %d" % (a, b, play[0], play[1], play[2], play.mean(), far, hud.mean(),
                             d.max()))
    if err_all:
        print("playfield error on edges of the reference: %.1f %%" % (100.0 * err_edges / err_all))


if __name__ == "__main__":
    main()
