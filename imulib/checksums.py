"""SHA-256 checksums of files and ``sha256sum``-style manifests (no science imported).

The data files (``data/MANIFEST.sha256``) and the committed figures
(``figures/MANIFEST.sha256``) are both recorded this way; :mod:`imulib.datasets` and
:mod:`imulib.tooling.figures` check them with these two functions.

Examples
--------
>>> import tempfile
>>> from pathlib import Path
>>> folder = Path(tempfile.mkdtemp())
>>> _ = (folder / "a.txt").write_bytes(b"abc")
>>> sha256_of(folder / "a.txt")[:16]
'ba7816bf8f01cfea'
>>> _ = (folder / "MANIFEST.sha256").write_text(f"{sha256_of(folder / 'a.txt')}  a.txt\\n")
>>> list(read_manifest(folder / "MANIFEST.sha256"))
['a.txt']
"""

from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["DataError", "read_manifest", "sha256_of"]


class DataError(RuntimeError):
    """A data file is missing or does not match its checksum, or a manifest is malformed."""


def sha256_of(file: Path) -> str:
    """SHA-256 hex digest of a file, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(file, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_manifest(manifest: Path) -> dict[str, str]:
    """Relative path → expected SHA-256, from a ``sha256sum`` style manifest.

    Blank lines and lines starting with ``#`` are ignored.

    Raises
    ------
    DataError
        A line that is not ``<64 hex digits>  <path>``, with the file and line number.
    """
    entries = {}
    for number, line in enumerate(Path(manifest).read_text().splitlines(), start=1):
        if not line.strip() or line.startswith("#"):
            continue
        digest, _, rel = line.partition("  ")
        if len(digest) != 64 or not rel:
            raise DataError(f"{manifest}, line {number}: not '<sha256>  <path>': {line!r}")
        entries[rel] = digest
    return entries
