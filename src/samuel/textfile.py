"""Reading a small text file that people write (a plan file, a sensor spec).

At most ``limit`` bytes and one more are read, so ``/dev/zero`` or a wrong path to a huge
file fails at once; the text must be UTF-8 (a byte that is not is placed as
``file:line:column``, the column in characters as an editor shows it, a lone CR ending a
line as LF does); a leading byte-order mark, which some Windows editors save, is dropped.
Every failure is one ``error`` naming the file.
"""

from __future__ import annotations

import os
from os import PathLike

from samuel.errors import SamuelError


def size_text(n: int) -> str:
    """``n`` bytes as a message says it: whole megabytes as MB."""
    return f"{n // 2**20} MB" if n % 2**20 == 0 else f"{n} bytes"


def _file_size(n: int) -> str:
    """A file's size as a message says it: ``17.4 MB``, or bytes below 10 MB, so that a
    file just above a limit does not read as equal to it."""
    return f"{n / 2**20:.1f} MB" if n >= 10 * 2**20 else f"{n:,} bytes"


def read_text(path: str | PathLike[str], limit: int, what: str,
              error: type[SamuelError] = SamuelError, about: str = "") -> str:
    """The text of ``path``, a ``what`` ("plan file") of at most ``limit`` bytes; ``about``:
    what a larger one is refused with (`` (a learned plan ... is under ...)``)."""
    try:
        with open(path, "rb") as f:
            data = f.read(limit + 1)
            try:
                size = os.fstat(f.fileno()).st_size
            except OSError:
                size = 0
    except OSError as e:
        raise error(f"cannot read {what} {path}: {e.strerror or e}") from None
    if len(data) > limit:
        said = f"is {_file_size(size)}" if size > limit else \
            f"is larger than {size_text(limit)}"  # a device or a pipe: no size
        raise error(f"{what} {path} {said}: a {what} is at most {size_text(limit)}{about}; "
                    f"is it the right file?")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        before = data[:e.start].decode("utf-8").removeprefix("\ufeff")  # valid up to there
        lines = before.replace("\r\n", "\n").replace("\r", "\n").split("\n")
        line, column = len(lines), len(lines[-1]) + 1  # in characters, as an editor counts
        raise error(f"{path}:{line}:{column}: {what} is not UTF-8 text (byte "
                    f"{data[e.start]:#04x}): save it as UTF-8") from None
    return text.removeprefix("\ufeff")
