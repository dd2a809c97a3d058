"""Numbers in a chapter's prose must come from its code.

Every number a chapter's Markdown states must be *supported*: equal, at the precision the
prose gives, to a number in the chapter's stored outputs (what its cells printed or
displayed, including Markdown built from computed values), or to a number in the source of
an ``assert`` cell or the parameters cell (the chapter's own inputs). So when a parameter or
a data set changes, re-executing the chapter makes the prose that quotes the old numbers fail
here instead of drifting silently.

What counts as "a number stated in prose": a decimal number (``0.22``, ``2.24``, ``1,500``,
``6.5``, ``10⁻⁶`` is read as 1e-6) or an integer of two or more digits, outside LaTeX math
(``$…$``), code spans and links. Not checked (the allow-list below): years (1900–2099),
figure, equation, section and chapter numbers (``Fig. 5.13``, ``eq. 4.21``, ``§6.2.2``,
``chapter 3``), page/iteration counts of the thesis's own figures (``2000 iterations``),
citations, and numbers in a cell tagged ``answers`` (the exercises' answers argue from the
outputs of a *changed* parameter, which the stored outputs do not contain).

What it cannot check: that the number means the same thing as the output it matches (a
``0.2`` in prose may match an unrelated ``0.2`` printed elsewhere in the chapter), numbers
written as words ("a quarter of a second"), numbers that a reader must derive (a ratio of
two printed values), and claims without numbers. Those remain the reviewer's job.

Numbers that cannot come from the chapter's code — a datasheet value, a constant of nature,
a number the thesis states — are listed in ``tests/prose_numbers_baseline.json`` with the
sentence they occur in. The file is a ratchet: a new unsupported number fails; fixing
one makes its entry stale, which fails too until the entry is removed.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
CHAPTERS = sorted((ROOT / "notebooks").glob("[0-9][0-9]-*.ipynb"))
BASELINE = Path(__file__).with_name("prose_numbers_baseline.json")

SUPERSCRIPT = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-")
NUMBER = re.compile(
    r"(?<![\w.^_/])(?:[−-])?\d{1,3}(?:,\d{3})+(?:\.\d+)?|(?<![\w.^_/])(?:[−-])?\d+(?:\.\d+)?"
)
POWER = re.compile(r"(?:(\d+(?:\.\d+)?)\s*×\s*)?10([⁻]?[⁰¹²³⁴⁵⁶⁷⁸⁹]+)")
# Context before a number that makes it a reference, not a quantity.
REFERENCE = re.compile(
    r"(?:(?:Figs?\.?|Şekil|eqs?\.?|§|chapters?|Chapter|Table|ch\.|Std|SP|No\.|exercise)\s*"
    r"(?:[\d.]+\s*(?:,|/|and|or|vs\.?|–|-)\s*)*"
    r"|[A-Za-z]+ et al\.,?\s*|\[\s*)$"
)


def _power(match) -> str:
    mantissa, exponent = match.group(1) or "1", match.group(2).translate(SUPERSCRIPT)
    return f"{mantissa}e{exponent}"


def _strip(markdown: str) -> str:
    text = re.sub(r'["“«][^"”»\n]{0,80}["”»]', " ", markdown)  # quotations of the thesis
    text = re.sub(r"\$\$.*?\$\$|\$[^$]*\$", " ", text, flags=re.S)  # LaTeX
    text = re.sub(r"^(#+)\s*[\d.]+", r"\1", text, flags=re.M)  # section numbers of headings
    text = re.sub(r"`[^`]*`", " ", text)  # code spans
    text = re.sub(r"\]\([^)]*\)", "]", text)  # link targets
    text = re.sub(r"https?://\S+", " ", text)
    return text


def prose_numbers(markdown: str):
    """``(text, value, decimals, sentence)`` for every checked number of a Markdown cell."""
    text = _strip(markdown)
    text = POWER.sub(_power, text)
    for m in re.finditer(r"(?<![\w.])\d+(?:\.\d+)?e-?\d+|" + NUMBER.pattern, text):
        raw = m.group(0)
        before = text[max(0, m.start() - 30) : m.start()]
        after = text[m.end() : m.end() + 2]
        if (
            REFERENCE.search(before)
            or re.match(r"[.–-]\d", after)
            or (before.endswith("(") and after[:1] == ")")
        ):
            continue  # Fig. 5.13, eq. 4.21, 5.9–5.12, 4.1.2, (4.33)
        plain = raw.replace("−", "-").replace(",", "")
        value = float(plain)
        decimals = None if "e" in plain else (len(plain.split(".")[1]) if "." in plain else 0)
        if decimals == 0 and abs(value) < 10:
            continue  # small counts: "two panels", "rank 1 of 2"
        if decimals == 0 and 1900 <= value <= 2099:
            continue  # years
        start = text.rfind(".", 0, m.start()) + 1
        end = text.find(". ", m.end())
        sentence = " ".join(text[start : end if end > 0 else None].split())
        yield raw, value, decimals, sentence


def output_numbers(nb) -> set[float]:
    """Every number in the stored outputs, the parameters cell and the assert cells."""
    chunks = []
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        tags = cell.get("metadata", {}).get("tags", [])
        if "parameters" in tags or re.search(r"^\s*assert\b", cell.source, re.M):
            chunks.append(cell.source)
        for out in cell.get("outputs", []):
            if "text" in out:
                chunks.append(out["text"])
            for kind in ("text/plain", "text/markdown"):
                chunks.append(out.get("data", {}).get(kind, ""))
    text = POWER.sub(_power, "\n".join(chunks))
    values = set()
    for m in re.finditer(r"[−-]?\d+(?:,\d{3})*(?:\.\d+)?(?:e[-+]?\d+)?", text):
        try:
            values.add(float(m.group(0).replace("−", "-").replace(",", "")))
        except ValueError:
            continue
    return values


def supported(value: float, decimals: int | None, outputs: set[float]) -> bool:
    """Is ``value`` (given to ``decimals`` places; None: in powers of ten) an output, rounded?"""
    for y in outputs:
        for candidate in (y, -y):
            if decimals is None:
                if value and math.isclose(candidate, value, rel_tol=0.05):
                    return True
            elif decimals or value == 0 or abs(value) < 1:
                if round(candidate, decimals) == value:
                    return True
            elif value and candidate and math.isclose(candidate, value, rel_tol=0.05):
                return True  # an integer like "220 m" for a printed 223.5
    return False


def unsupported(path: Path):
    nb = nbformat.read(path, as_version=4)
    outputs = output_numbers(nb)
    found = []
    for cell in nb.cells:
        if cell.cell_type != "markdown" or "answers" in cell.get("metadata", {}).get("tags", []):
            continue
        for raw, value, decimals, sentence in prose_numbers(cell.source):
            if not supported(value, decimals, outputs):
                found.append(f"{raw} | {sentence[:160]}")
    return found


def test_the_extractor_reads_numbers_and_skips_references():
    md = (
        "Fig. 5.13 (eq. 4.21, eqs. 4.6 / 4.30, §6.2.2; Bar-Shalom 2001) shows 0.22 s,"
        ' 1,500 samples, 10⁻⁶, 4.3 × 10⁻⁸, "5000 iterasyon" and $x = 3.5$.'
    )
    assert [n[1] for n in prose_numbers(md)] == [0.22, 1500.0, 1e-6, 4.3e-8]
    assert supported(4.3e-8, None, {4.328e-08}) and not supported(1e-8, None, {4.15e-08})
    assert supported(0.22, 2, {0.2187}) and not supported(0.1, 1, {0.2187})
    assert supported(220.0, 0, {223.4}) and not supported(2.24, 2, {2.0})


@pytest.mark.parametrize("path", CHAPTERS, ids=lambda p: p.stem)
def test_prose_numbers_come_from_the_outputs(path):
    baseline = json.loads(BASELINE.read_text(encoding="utf-8")).get(path.name, [])
    found = unsupported(path)
    new = [f for f in found if f not in baseline]
    stale = [b for b in baseline if b not in found]
    assert not new, f"{path.name}: numbers in prose that no output supports:\n" + "\n".join(new)
    assert not stale, f"{path.name}: fixed — remove from {BASELINE.name}:\n" + "\n".join(stale)


if __name__ == "__main__":  # write the baseline: python tests/test_prose_numbers.py
    BASELINE.write_text(
        json.dumps({p.name: unsupported(p) for p in CHAPTERS}, ensure_ascii=False, indent=1) + "\n",
        encoding="utf-8",
    )
