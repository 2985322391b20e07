"""The package's exception root, so callers can catch every samuel error with one clause."""

from __future__ import annotations


class SamuelError(Exception):
    """Root of every error samuel raises on purpose (bad input, bad state)."""


def number_text(x: float) -> str:
    """A number as a message quotes it: ``25``, ``0.5``, ``20000`` (not ``20000.0``)."""
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e16:
        return str(int(x))
    return str(x)


def span(lo: object, hi: object) -> str:
    """``lo .. hi`` as a message writes a range: the one value alone when both ends are
    the same (``0``, not ``0 .. 0``)."""
    return str(lo) if lo == hi else f"{lo} .. {hi}"


def indices(n: int) -> str:
    """The value indices of something with ``n`` values: ``indices 0 .. 4``, ``index
    0``, ``no indices``."""
    if n <= 0:
        return "no indices"
    return "index 0" if n == 1 else f"indices 0 .. {n - 1}"


def one_line(e: BaseException) -> str:
    """Another library's exception as ``Type: the first line of its message``, for a
    one-line error that names what failed."""
    lines = [t.strip() for t in str(e).splitlines() if t.strip()]
    return f"{type(e).__name__}: {lines[0]}" if lines else type(e).__name__


QUOTED_WIDTH = 40
"""The most characters of a word a message quotes (a 5 MB word is quoted by its start)."""


def quoted(word: object, limit: int = QUOTED_WIDTH) -> str:
    """``'word'`` as a message quotes a name or a word found: escaped as ``repr`` does, a
    longer one than ``limit`` cut to its start and ``...``."""
    text = str(word)
    if len(text) <= limit:
        return repr(text)
    return repr(text[:limit] + "...")


class RuleSyntaxError(SamuelError, ValueError):
    """A plan file that does not parse, or names a sensor, control or value it may not.

    The message names the file, line and column, shows the line with a caret under the
    column (a line longer than ``SHOWN_WIDTH``, cut around it), and, for a misspelt name,
    the closest valid one.
    """

    def __init__(
        self,
        message: str,
        *,
        filename: str = "<plan>",
        line: int | None = None,
        column: int | None = None,
        source: str | None = None,
    ) -> None:
        self.reason = message
        self.filename = filename
        self.line = line
        self.column = column
        text = message
        if line is not None:
            where = f"{filename}:{line}:{column or 1}"
            text = f"{where}: {message}"
            if source is not None:
                # the lexer counts lines at "\n" only; splitlines() also splits at
                # \x0b, \x0c, \x1c.. and would put the caret past a cut line
                lines = [t.removesuffix("\r") for t in source.split("\n")]
                if 1 <= line <= len(lines):
                    # a control byte would reach the terminal raw: one printable
                    # stand-in each keeps the caret under its column
                    shown, at = _cut(lines[line - 1].expandtabs(1), max((column or 1) - 1, 0))
                    shown = "".join(c if c.isprintable() else "\ufffd" for c in shown)
                    text += f"\n    {shown}\n    {' ' * at}^"
        else:
            text = f"{filename}: {message}"
        super().__init__(text)
        self._source = source

    def __reduce__(self):  # from a worker process: the parts, not the text (its args),
        return (_rule_syntax_error, (self.reason, self.filename, self.line,  # which
                                     self.column, self._source))  # would be re-prefixed


def _rule_syntax_error(reason: str, filename: str, line: int | None, column: int | None,
                       source: str | None) -> RuleSyntaxError:
    return RuleSyntaxError(reason, filename=filename, line=line, column=column, source=source)


SHOWN_WIDTH = 100
"""The most characters of a source line an error shows (a JSON file given as a plan is one
line of tens of thousands): a longer one is cut around the column, with ``...`` marks."""


def _cut(text: str, at: int) -> tuple[str, int]:
    """``text`` cut to ``SHOWN_WIDTH`` characters around position ``at`` (``...`` where
    cut), and where ``at`` then is."""
    if len(text) <= SHOWN_WIDTH:
        return text, at
    start = min(max(at - SHOWN_WIDTH // 2, 0), len(text) - SHOWN_WIDTH)
    end = start + SHOWN_WIDTH
    head, tail = ("..." if start > 0 else ""), ("..." if end < len(text) else "")
    return head + text[start:end] + tail, len(head) + at - start


class SamuelWarning(UserWarning):
    """Root of the warnings samuel gives on purpose: something given is ignored or
    doubtful, but the run goes on (the CLI prints each as one ``samuel: warning:`` line)."""


class SpecWarning(SamuelWarning):
    """A sensor spec file says something that changes nothing: a key its entry's kind
    does not use, a Box control value outside the action space's bounds. Refusing it
    would stop ``--resume`` of a run made with the file (its digest is stored)."""


class DomainError(SamuelError, ValueError):
    """An unknown domain, or a domain option that is unknown or out of range."""


class DomainImportError(DomainError):
    """A domain's module that cannot be imported (a ``gym:MODULE:ENV_ID``'s ``MODULE``):
    raised in a Dask worker, it says the workers lack what this process has."""


class ConfigError(SamuelError, ValueError):
    """A learning setting that is unknown, of the wrong type, or out of range."""


def closest(name: str, candidates: list[str] | tuple[str, ...]) -> str | None:
    """The candidate most like ``name`` (for 'did you mean'), or None if none is close."""
    import difflib

    found = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return found[0] if found else None


def did_you_mean(name: str, candidates: list[str] | tuple[str, ...], prefix: str = "") -> str:
    """A ' (did you mean X?)' suffix, or '' when nothing is close (``prefix`` goes before
    X: the ``MODULE:`` of a Gymnasium id)."""
    best = closest(name, candidates)
    return f" (did you mean {prefix + best!r}?)" if best else ""


class EvaluationError(SamuelError, RuntimeError):
    """The world model failed while evaluating a plan: names the plan and episode seed."""
