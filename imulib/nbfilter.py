"""Git clean filter for the chapters: what JupyterLab's kernel writes is left out of git.

Opening a chapter in JupyterLab starts its kernel, which writes the Python version it runs
(``metadata.language_info.version``, e.g. ``"3.11.7"``) into the notebook; autosave then
rewrites the file. The executed chapters are committed without that field (the runner strips
it), so on any other 3.11.x a reader who only opened a chapter would see ``git status`` dirty.
``.gitattributes`` routes ``notebooks/*.ipynb`` through this filter, which removes the field
and writes the notebook as Jupyter does (one-space indent, sorted keys, UTF-8, final newline),
so git compares and commits the notebook without it; the file on disk is left as saved.
``make env`` registers the filter in the checkout's ``.git/config``.

Run by file path (``python3 imulib/nbfilter.py < in > out``): it needs only the standard library,
so ``git status`` stays fast. Input that is not a notebook passes through unchanged.
"""

from __future__ import annotations

import json
import sys

#: Metadata written by a kernel or the front end, not by an author: (section, key) pairs.
VOLATILE = (("language_info", "version"),)


def clean(text: str) -> str:
    """The notebook ``text`` without the :data:`VOLATILE` metadata, in Jupyter's layout."""
    try:
        nb = json.loads(text)
    except ValueError:
        return text
    if not isinstance(nb, dict) or "cells" not in nb:
        return text
    metadata = nb.get("metadata", {})
    for section, key in VOLATILE:
        metadata.get(section, {}).pop(key, None)
    return json.dumps(nb, indent=1, sort_keys=True, ensure_ascii=False) + "\n"


def main() -> int:
    data = sys.stdin.buffer.read().decode("utf-8")
    sys.stdout.buffer.write(clean(data).encode("utf-8"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
