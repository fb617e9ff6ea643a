"""Writes the FLIP test images (report::flip's test), deterministically: python3 make.py.

reference.png is rendering-like (a sky gradient, a shaded ball, a floor and per-pixel
noise); each other image is one kind of difference from it. Pure Python, no numpy.
"""

import math
import struct
import zlib

W, H = 64, 48


def lcg(seed):
    state = seed
    while True:
        state = (state * 6364136223846793005 + 1442695040888963407) % 2**64
        yield (state >> 33) / 2**31


def reference():
    rand = lcg(7)
    img = []
    for y in range(H):
        row = []
        for x in range(W):
            if y < 30:
                c = [0.35 + 0.3 * y / 30, 0.55 + 0.25 * y / 30, 0.9]  # sky
            else:
                check = ((x // 8) + (y // 6)) % 2
                c = [0.45, 0.4, 0.3] if check else [0.6, 0.55, 0.45]  # floor
            dx, dy = (x - 40) / 12, (y - 24) / 12
            if dx * dx + dy * dy < 1:  # a ball lit from the top left
                nz = math.sqrt(1 - dx * dx - dy * dy)
                lit = max(0.0, -0.5 * dx - 0.5 * dy + 0.7 * nz)
                c = [0.9 * lit + 0.05, 0.3 * lit + 0.03, 0.2 * lit + 0.03]
            n = (next(rand) - 0.5) * 0.08
            row.append([min(1.0, max(0.0, v + n)) for v in c])
        img.append(row)
    return img


def blurred(img):
    def at(x, y):
        return img[min(H - 1, max(0, y))][min(W - 1, max(0, x))]

    return [
        [
            [sum(at(x + i, y + j)[k] for i in (-1, 0, 1) for j in (-1, 0, 1)) / 9 for k in range(3)]
            for x in range(W)
        ]
        for y in range(H)
    ]


def shifted(img):
    return [[[min(1.0, p[0] * 1.08 + 0.03), p[1], max(0.0, p[2] * 0.9)] for p in row] for row in img]


def noisier(img):
    rand = lcg(11)
    return [[[min(1.0, max(0.0, v + (next(rand) - 0.5) * 0.25)) for v in p] for p in row] for row in img]


def write_png(path, img):
    raw = b"".join(
        b"\0" + bytes(int(v * 255 + 0.5) for p in row for v in p) for row in img
    )

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n")
        f.write(chunk(b"IHDR", struct.pack(">IIBBBBB", W, H, 8, 2, 0, 0, 0)))
        f.write(chunk(b"IDAT", zlib.compress(raw, 9)))
        f.write(chunk(b"IEND", b""))


ref = reference()
write_png("reference.png", ref)
write_png("blurred.png", blurred(ref))
write_png("shifted.png", shifted(ref))
write_png("noisier.png", noisier(ref))
