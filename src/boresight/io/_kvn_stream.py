"""The lines and KVN items of a CCSDS KVN file (the AEM), streamed in 1 MB blocks.

The checks are those of :func:`boresight._lexing.read_lines` (UTF-8, a byte-order mark stripped,
``\\n`` or ``\\r\\n``, at most :data:`~boresight._lexing.MAX_LINE` characters a line, no NUL or lone
CR, the last line ended unless it is an end marker, the file cap), with the same messages, but no
line of text is kept beyond the current block: memory is bounded by the block, not by the file
(docs/reliability.md §29).

``read_lines`` checks the whole file before a reader sees a line, so its defects rank: a UTF-8
defect anywhere, then an unended last line, then the first line too long or holding a NUL or lone
CR, then the first line that is not KVN (:func:`kvn_items`), then the reader's own errors. A stream
meets them in file order instead; to give the same error for the same file, a defect is held while
the rest of the file is scanned for one that ranks before it, and a reader that fails reads the
rest of the items first (``boresight.io.aem_reader``).
"""

import pathlib

from .._checks import check_input_file
from .._lexing import MAX_EPHEMERIS_BYTES, MAX_LINE
from ..errors import ParseError
from ._kvn import KVN_LINE, TEXT

__all__ = ["KvnLines", "kvn_items"]

_BLOCK_BYTES = 1 << 20
_BOM = b"\xef\xbb\xbf"
_UNENDED = "the last line has no line end: truncated file? (complete the record and end it with a newline)"
_LONG = f"line longer than {MAX_LINE} characters"
_CONTROL = "control character (NUL or lone CR) in line"


def _char_cut(data):
    """Where to cut ``data`` so that no UTF-8 sequence is split: before a lead byte among the last three
    bytes (the sequence may go on in the next block), else at the end."""
    for i in range(len(data) - 1, max(len(data) - 4, -1), -1):
        if data[i] & 0xC0 != 0x80:  # not a continuation byte
            return i if data[i] >= 0xC0 else len(data)
    return len(data)


def _first_bad(lines, text):
    """``(index, problem, text)`` of the first line too long or with a NUL or lone CR, or None.

    ``lines`` (of the decoded block ``text``) lose their ``\\r`` of a ``\\r\\n`` end, in place.
    """
    crlf = "\r" in text
    if crlf:
        lines[:] = [ln.removesuffix("\r") for ln in lines]
    if (
        max(map(len, lines), default=0) <= MAX_LINE
        and "\x00" not in text
        and not (crlf and any("\r" in ln for ln in lines))
    ):
        return None
    for j, ln in enumerate(lines):
        if len(ln) > MAX_LINE:
            return j, _LONG, ln[:80]
        if "\x00" in ln or "\r" in ln:
            return j, _CONTROL, ln
    return None  # pragma: no cover


class KvnLines:
    """The lines ``(number, text)`` of a KVN file, line ends removed, checked as by ``read_lines``.

    Iterate once. ``n_lines`` (the number of lines, as ``len(read_lines(path))``) is set once the
    iteration has ended. ``end_markers``: as for :func:`boresight._lexing.read_text_lines`.
    """

    def __init__(self, path, *, end_markers=(), max_bytes=MAX_EPHEMERIS_BYTES):
        self.path = pathlib.Path(path)
        self.end_markers = tuple(end_markers)
        self.n_lines = None
        self.size = self.offset = 0  # file size; offset of the lines being read (a reader's estimates)
        self._max, self._block, self._bom, self._read = max_bytes, _BLOCK_BYTES, 0, 0
        self._it = self._lines()

    def __iter__(self):
        return self._it

    def _fail(self, problem, line=None, text=None):
        return ParseError(problem, path=self.path, line=line, text=text)

    def _next_block(self, fh):
        try:
            block = fh.read(self._block)
        except OSError as exc:
            raise self._fail(f"cannot read file: {exc.strerror or exc}") from None
        self._read += len(block)
        if self._read > self._max:  # grew while read
            raise self._fail(f"file is larger than the reader's cap of {self._max} bytes")
        return block

    def _decode(self, raw, pos, first):
        """Text of the bytes ``raw`` at file offset ``pos`` (line ``first``); the UTF-8 defect otherwise,
        its byte counted, as ``read_lines`` counts it, after the byte-order mark."""
        try:
            return str(raw, "utf-8")  # raw may be a memoryview: no copy of the block
        except UnicodeDecodeError as exc:
            line = first + bytes(raw[: exc.start]).count(b"\n")
            raise self._fail(f"not UTF-8 text (byte {pos - self._bom + exc.start})", line) from None

    def _lines(self):
        try:
            self.size = check_input_file(self.path, self._max)
            fh = open(self.path, "rb")  # noqa: SIM115 (closed by the with below, in this generator)
        except OSError as exc:
            raise self._fail(f"cannot read file: {exc.strerror or exc}") from None
        with fh:
            yield from self._stream(fh)

    def _stream(self, fh):
        data = self._next_block(fh)
        while len(data) < len(_BOM) and (more := self._next_block(fh)):
            data += more
        if data.startswith(_BOM):
            data, self._bom = data[3:], 3
        pos, first = self._bom, 1  # file offset and line number of data[0]
        while True:
            cut = data.rfind(b"\n") + 1
            if cut:
                text = self._decode(memoryview(data)[:cut], pos, first)
                data = data[cut:]
                lines = text.split("\n")
                lines.pop()
                bad = _first_bad(lines, text)
                del text
                if bad is not None:
                    held = (first + bad[0], bad[1], bad[2])
                    yield from self._scan(fh, data, pos + cut, first + len(lines), held)
                self.offset = pos
                yield from zip(range(first, first + len(lines)), lines, strict=True)
                pos, first = pos + cut, first + len(lines)
                del lines
            elif len(data) > 4 * (MAX_LINE + 2):  # > MAX_LINE + 2 characters, if they are UTF-8
                head = self._decode(data[: _char_cut(data)], pos, first)
                yield from self._scan(fh, data, pos, first, (first, _LONG, head[:80]))
            block = self._next_block(fh)
            if not block:
                break
            data += block
            del block  # one copy of the block held, not two
        self.n_lines = first - 1
        if data:  # the last line has no line end
            text = self._decode(data, pos, first)
            if text.strip() not in self.end_markers:
                raise self._fail(_UNENDED, first, text)
            last = [text]
            bad = _first_bad(last, text)
            if bad is not None:
                raise self._fail(bad[1], first, bad[2])
            self.n_lines = first
            yield first, last[0]

    def _scan(self, fh, data, pos, first, held):
        """After the line defect ``held = (line, problem, text)``: check the rest's UTF-8 and last line,
        which rank before it, then raise it (a generator that never yields)."""
        last = pos  # file offset of the start of the last line
        while True:
            block = self._next_block(fh)
            data += block
            cut = _char_cut(data) if block else len(data)
            self._decode(data[:cut], pos, first)
            if (j := data.rfind(b"\n", 0, cut)) >= 0:
                last = pos + j + 1
            first += data.count(b"\n", 0, cut)
            pos, data = pos + cut, data[cut:]
            if not block:
                break
        if last < pos:  # read the unended last line back: the only text an error needs
            fh.seek(last)
            text = fh.read(pos - last).decode("utf-8")
            if text.strip() not in self.end_markers:
                raise self._fail(_UNENDED, first, text)
        raise self._fail(held[1], held[0], held[2])
        yield  # pragma: no cover (makes this a generator)


def kvn_items(path, lines):
    """``(line, kind, keyword, value, raw)`` of the non-blank ``lines``: kind ``kv``, ``comment``,
    ``delim`` or ``data``; a line that is not one is a ParseError (after the rest of ``lines`` has
    been read: a defect of the file's text there ranks first)."""
    in_data = False
    it = iter(lines)
    for k, raw in it:
        ln = raw.strip()
        if not ln:
            continue
        problem = None
        if not TEXT.match(ln.replace("\t", " ")):
            problem = ("non-ASCII or control character (KVN is ASCII)", None)
        elif ln == "COMMENT" or ln.startswith(("COMMENT ", "COMMENT\t")):
            yield k, "comment", "COMMENT", ln[7:].strip(), raw
        elif ln in ("META_START", "META_STOP", "DATA_START", "DATA_STOP"):
            in_data = ln == "DATA_START"
            yield k, "delim", ln, None, raw
        elif in_data and "=" not in ln:
            yield k, "data", None, ln, raw
        elif (m := KVN_LINE.match(ln)) is None:
            what = "a data line, COMMENT or DATA_STOP" if in_data else "'KEYWORD = value' or COMMENT"
            problem = (f"expected {what}", None)
        elif not m[2]:
            problem = ("empty value", m[1])
        else:
            yield k, "kv", m[1], m[2], raw
        if problem is not None:
            for _ in it:  # the lines' own defects rank before this one
                pass
            raise ParseError(problem[0], path=path, line=k, field=problem[1], text=raw)
