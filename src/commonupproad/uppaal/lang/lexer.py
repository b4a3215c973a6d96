"""Tokeniser for UPPAAL's C-like declaration and label language."""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import Error

KEYWORDS = frozenset(
    """typedef struct const urgent broadcast meta hybrid int bool double clock chan void
    scalar true false if else for while do return break continue forall exists sum
    system progress priority default select guard sync assign process state commit
    init trans and or not imply""".split()
)
# Words that are keywords of the language proper (the rest are only reserved in
# sections we do not parse, so they stay identifiers).
RESERVED = frozenset(
    """typedef struct const urgent broadcast meta hybrid int bool double clock chan void
    scalar true false if else for while do return break continue forall exists sum
    system and or not imply""".split()
)

# Longest first.
PUNCT = [
    "<<=", ">>=",
    "==", "!=", "<=", ">=", "&&", "||", "++", "--", "+=", "-=", "*=", "/=", "%=",
    "&=", "|=", "^=", "<<", ">>", "->", "::", ":=",
    "+", "-", "*", "/", "%", "<", ">", "=", "!", "~", "&", "|", "^", "?", ":",
    ";", ",", ".", "(", ")", "[", "]", "{", "}", "'", "#",
]


@dataclass(frozen=True)
class Token:
    kind: str  # 'id', 'kw', 'int', 'double', 'string', 'op', 'eof'
    text: str
    line: int
    col: int

    def __repr__(self) -> str:  # pragma: no cover - debugging aid
        return f"Token({self.kind},{self.text!r},{self.line}:{self.col})"


class LexError(Error):
    def __init__(self, message: str, line: int, col: int):
        super().__init__(message)
        self.message = message
        self.line = line
        self.col = col


def tokenize(text: str) -> list[Token]:
    """Split ``text`` into tokens; positions are 1-based line and column."""
    toks: list[Token] = []
    i = 0
    n = len(text)
    line = 1
    line_start = 0

    while i < n:
        c = text[i]
        if c == "\n":
            line += 1
            i += 1
            line_start = i
            continue
        if c in " \t\r\f\v\u00a0":
            i += 1
            continue
        col = i - line_start + 1
        if text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        if text.startswith("/*", i):
            j = text.find("*/", i + 2)
            if j < 0:
                raise LexError("unterminated comment", line, col)
            chunk = text[i:j + 2]
            nl = chunk.count("\n")
            if nl:
                line += nl
                line_start = i + chunk.rfind("\n") + 1
            i = j + 2
            continue
        if c.isalpha() or c == "_":
            j = i + 1
            while j < n and (text[j].isalnum() or text[j] == "_"):
                j += 1
            word = text[i:j]
            toks.append(Token("kw" if word in RESERVED else "id", word, line, col))
            i = j
            continue
        if c.isdigit() or (c == "." and i + 1 < n and text[i + 1].isdigit()):
            j = i
            is_double = False
            while j < n and text[j].isdigit():
                j += 1
            if j < n and text[j] == "." and not (j + 1 < n and text[j + 1] == "."):
                is_double = True
                j += 1
                while j < n and text[j].isdigit():
                    j += 1
            if j < n and text[j] in "eE":
                k = j + 1
                if k < n and text[k] in "+-":
                    k += 1
                if k < n and text[k].isdigit():
                    is_double = True
                    j = k
                    while j < n and text[j].isdigit():
                        j += 1
            if j < n and (text[j].isalpha() or text[j] == "_"):
                raise LexError(f"malformed number '{text[i:j + 1]}'", line, col)
            toks.append(Token("double" if is_double else "int", text[i:j], line, col))
            i = j
            continue
        if c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                if text[j] == "\n":
                    break
                j += 2 if text[j] == "\\" else 1
            if j >= n or text[j] != '"':
                raise LexError("unterminated string literal", line, col)
            toks.append(Token("string", text[i:j + 1], line, col))
            i = j + 1
            continue
        for p in PUNCT:
            if text.startswith(p, i):
                toks.append(Token("op", p, line, col))
                i += len(p)
                break
        else:
            raise LexError(f"unexpected character {c!r}", line, col)
    toks.append(Token("eof", "", line, i - line_start + 1))
    return toks
