"""Image similarity of two renders of the same frame (docs/viewer.md), with
numpy and scipy only (a PNG decoder from the PNG specification is below).

  usage: compare_images.py <a> <b>

Each of a, b is a .png file, or a text file (a page's DOM) holding
<pre id="ethead-frame">data:image/png;base64,...</pre>. Prints JSON:
  iou   intersection over union of the foreground masks (pixels whose largest
        channel differs from the background colour (41, 43, 51) by more than 12)
  mad   mean absolute difference of the RGB values (0..255) over the union of
        the masks
  ssim  mean structural similarity (Wang et al. 2004: Gaussian window
        sigma 1.5, K1 0.01, K2 0.03) of the grey images over the whole image
"""
import base64
import json
import re
import struct
import sys
import zlib

import numpy as np
from scipy.ndimage import gaussian_filter

BACKGROUND = np.array([41, 43, 51], dtype=np.float64)


def decode_png(data):
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    at, idat, header = 8, b"", None
    while at < len(data):
        length, kind = struct.unpack_from(">I4s", data, at)
        body = data[at + 8:at + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        at += 12 + length
    width, height, depth, colour, _, _, interlace = header
    assert depth == 8 and interlace == 0 and colour in (2, 6), header
    channels = 3 if colour == 2 else 4
    raw = zlib.decompress(idat)
    stride = width * channels
    img = np.zeros((height, stride), dtype=np.int64)
    prev = np.zeros(stride, dtype=np.int64)
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = np.frombuffer(raw, dtype=np.uint8, count=stride,
                             offset=y * (stride + 1) + 1).astype(np.int64)
        if f == 0:
            cur = line
        elif f == 2:
            cur = (line + prev) & 255
        else:  # Sub, Average, Paeth depend on the pixel to the left: per pixel
            cur = np.zeros(stride, dtype=np.int64)
            for x in range(stride):
                a = cur[x - channels] if x >= channels else 0
                b = prev[x]
                c = prev[x - channels] if x >= channels else 0
                if f == 1:
                    p = a
                elif f == 3:
                    p = (a + b) // 2
                else:
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[x] = (line[x] + p) & 255
        img[y] = cur
        prev = cur
    return img.reshape(height, width, channels)[:, :, :3].astype(np.float64)


def read_image(path):
    data = open(path, "rb").read()
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return decode_png(data)
    m = re.search(rb'id="ethead-frame">data:image/png;base64,([A-Za-z0-9+/=]+)<', data)
    assert m, "%s: no PNG and no ethead-frame data URL" % path
    return decode_png(base64.b64decode(m.group(1)))


def ssim(a, b):
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2
    f = lambda x: gaussian_filter(x, 1.5, truncate=3.5)
    mu_a, mu_b = f(a), f(b)
    va, vb, cov = f(a * a) - mu_a ** 2, f(b * b) - mu_b ** 2, f(a * b) - mu_a * mu_b
    s = ((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / ((mu_a ** 2 + mu_b ** 2 + c1) * (va + vb + c2))
    return float(s.mean())


def main():
    a, b = read_image(sys.argv[1]), read_image(sys.argv[2])
    assert a.shape == b.shape, "sizes differ: %s vs %s" % (a.shape, b.shape)
    ma = np.abs(a - BACKGROUND).max(axis=2) > 12
    mb = np.abs(b - BACKGROUND).max(axis=2) > 12
    union = ma | mb
    grey = lambda x: x @ np.array([0.299, 0.587, 0.114])
    print(json.dumps({
        "size": list(a.shape[:2]),
        "iou": float((ma & mb).sum() / max(1, union.sum())),
        "mad": float(np.abs(a - b)[union].mean()) if union.any() else 0.0,
        "ssim": ssim(grey(a), grey(b)),
        "foreground": [int(ma.sum()), int(mb.sum())],
    }))


if __name__ == "__main__":
    main()
