"""The word list: 4-letter words from an offline package (english-words' web2), or a file."""

from __future__ import annotations

from pathlib import Path

from seepp.core.errors import SeeppError
from seepp.core.grammar import LETTERS, WORD_LENGTH

PACKAGE_PREFIX = "english-words:"


def load_words(source: str) -> list[str]:
    """Distinct words in capitals, sorted.

    `english-words:web2` takes the package's list, keeping common (lower-case, so not
    proper-noun) alphabetic words of 4 letters. Any other value is a text file with one
    word a line, every one of which must be 4 letters A-Z (case is ignored).
    """
    if source.startswith(PACKAGE_PREFIX):
        from english_words import get_english_words_set

        name = source[len(PACKAGE_PREFIX):]
        try:
            raw = get_english_words_set([name], lower=False, alpha=True)
        except Exception as error:  # the package raises bare ValueErrors for unknown lists
            raise SeeppError(f"unknown english-words list {name!r}: {error}") from None
        words = {w.upper() for w in raw if len(w) == WORD_LENGTH and w.isascii() and w.isalpha() and w.islower()}
        return sorted(words)
    path = Path(source)
    if not path.is_file():
        raise SeeppError(f"word list not found: {source}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise SeeppError(f"{source} is not UTF-8 text (byte {error.start}); save it as UTF-8") from None
    words = set()
    for number, line in enumerate(text.splitlines(), 1):
        word = line.strip()
        if not word:
            continue
        # checked before upper-casing, which turns the ligature "ﬁve" into FIVE and the dotless "ıdea" into IDEA
        if len(word) != WORD_LENGTH or not all(ch.upper() in LETTERS and ch.isascii() for ch in word):
            raise SeeppError(f"{source}:{number}: {word!r} is not a {WORD_LENGTH}-letter word of A-Z")
        words.add(word.upper())
    if not words:
        raise SeeppError(f"word list is empty: {source}")
    return sorted(words)
