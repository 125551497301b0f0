"""Contact sheets: a grid of renders with text labels, as an 8-bit PNG (numpy only, no bpy).

Labels use a built-in 5 × 7 pixel font (upper case, digits and a little punctuation), so no
imaging library is needed.
"""

import numpy as np

from ..core.render import to_srgb8, write_png

__all__ = ["text_image", "contact_sheet"]

_FONT = {  # 7 rows of 5 bits each (HD44780-style 5 × 7 glyphs), hex
    "0": "0E11131519110E", "1": "040C040404040E", "2": "0E11010204081F", "3": "1F02040201110E",
    "4": "02060A121F0202", "5": "1F101E0101110E", "6": "0608101E11110E", "7": "1F010204080808",
    "8": "0E11110E11110E", "9": "0E11110F01020C", "A": "0E1111111F1111", "B": "1E11111E11111E",
    "C": "0E11101010110E", "D": "1C12111111121C", "E": "1F10101E10101F", "F": "1F10101E101010",
    "G": "0E11101711110F", "H": "1111111F111111", "I": "0E04040404040E", "J": "0702020202120C",
    "K": "11121418141211", "L": "1010101010101F", "M": "111B1515111111", "N": "11111915131111",
    "O": "0E11111111110E", "P": "1E11111E101010", "Q": "0E11111115120D", "R": "1E11111E141211",
    "S": "0F10100E01011E", "T": "1F040404040404", "U": "1111111111110E", "V": "11111111110A04",
    "W": "1111111515150A", "X": "11110A040A1111", "Y": "1111110A040404", "Z": "1F01020408101F",
    ".": "00000000000C0C", "-": "0000001F000000", ":": "000C0C000C0C00", "(": "02040808080402",
    ")": "08040202020408", "/": "00010204081000", "=": "00001F001F0000", " ": "00000000000000",
    "?": "0E110102040004", "%": "18190204081303", "+": "0004041F040400", ",": "00000000000C04",
    "_": "0000000000001F",
}


def _glyph(ch):
    code = _FONT.get(ch.upper(), _FONT["?"])
    rows = [int(code[2 * i:2 * i + 2], 16) for i in range(7)]
    return np.array([[(r >> (4 - c)) & 1 for c in range(5)] for r in rows], dtype=bool)


def text_image(text, scale=2):
    """A boolean bitmap (7·scale, 6·scale·len) of ``text`` in the built-in font."""
    if not text:
        return np.zeros((7 * scale, scale), dtype=bool)
    cells = [np.pad(_glyph(ch), ((0, 0), (0, 1))) for ch in text]
    bitmap = np.concatenate(cells, axis=1)
    return np.kron(bitmap, np.ones((scale, scale), dtype=bool))


def contact_sheet(path, rows, column_titles=(), row_titles=(), exposure=0.0, gap=6, scale=2):
    """Write a PNG grid: ``rows`` is a list of rows, each a list of ``(image, label)`` with
    linear float images (H, W, 3), all the same size; labels go under each image."""
    h, w = np.asarray(rows[0][0][0]).shape[:2]
    line = 7 * scale + 4
    left = max([text_image(t, scale).shape[1] for t in row_titles] + [0]) + (gap if row_titles else 0)
    top = line if column_titles else 0
    n_cols = max(len(r) for r in rows)
    height = top + len(rows) * (h + line + gap) + gap
    width = left + n_cols * (w + gap) + gap
    sheet = np.full((height, width, 3), 24, dtype=np.uint8)

    def put_text(text, y, x):
        bitmap = text_image(text, scale)
        bh, bw = bitmap.shape
        bw = min(bw, width - x)
        sheet[y:y + bh, x:x + bw][bitmap[:, :bw]] = 230

    for c, title in enumerate(column_titles):
        put_text(title, 2, left + gap + c * (w + gap))
    for r, row in enumerate(rows):
        y = top + gap + r * (h + line + gap)
        if r < len(row_titles):
            put_text(row_titles[r], y + h // 2 - 7 * scale // 2, gap)
        for c, (image, label) in enumerate(row):
            x = left + gap + c * (w + gap)
            sheet[y:y + h, x:x + w] = to_srgb8(image, exposure)
            put_text(label, y + h + 2, x)
    return write_png(path, sheet)
