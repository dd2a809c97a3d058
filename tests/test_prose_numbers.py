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

Numbers with a unit or a percentage are held to more (:func:`check_bindings`): each one is
*bound*, in ``tests/prose_bindings.json``, to the value it quotes — a prose fragment with ``{}``
where the number stands, and either a regular expression over the executed chapter's outputs
(and parameters cell) that captures that one value, optionally scaled (a share printed as 0.982
quoted as 98 %), or a value with its source (datasheet, thesis, data card, constant). The test
fails when a bound number and its value disagree at the precision the prose gives, when a
fragment or an output pattern does not match exactly once, and when a quantity is bound to
nothing. Chapters not yet bound list their unbound quantities under ``pending`` (a ratchet,
like the baseline below): that pins the text, not the value. A chapter without an entry in
that file keeps the older, looser check below for its quantities too. The mutation
test scales every quantity of a chapter's prose by 1.37, one at a time, and asserts that the
check fails on each.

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

from imulib import layout

ROOT = Path(__file__).resolve().parents[1]
CHAPTERS = layout.chapters()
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
    r"|[A-Za-z]+ et al\.,?\s*|arXiv:\s*|\[\s*)$"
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


# ---------------------------------------------------------------------------------------------
# Numbers with a unit or a percentage: bound, one by one, to the value they quote.
# ---------------------------------------------------------------------------------------------

#: Units (and %) that make a prose number a quantity that must be bound or sourced.
UNITS = (
    r"(?:%|‰|ppm|µg/√Hz|µg/√s|µg·s|µg/s|µg|mg/LSB|mg|g\b|m/s²/√Hz|m/s²|m/s/√s|mm/s|cm/s|m/s|"
    r"mm|cm|km|µm|nm|m²/s³|m²/s⁴|m²/s⁵|m\b|ms|µs|s\b|min\b|h\b|kHz|MHz|Hz|°/s|°/h|°C|°|"
    r"mdps/LSB|dps|rad/s|mrad|rad|µT|mgauss|gauss|V\b|mA|MB|GB|LSB|samples?\b|dB|fF|pF)"
)
QNUM = r"[−-]?\d+(?:,\d{3})*(?:\.\d+)?(?:e-?\d+)?"
QUANTITY = re.compile(rf"(?<![\w.^_/−-])({QNUM})(?:\s*[–-]\s*({QNUM}))?\s*(?:×\s*)?(?:{UNITS})")
BINDINGS = Path(__file__).with_name("prose_bindings.json")


def _value(raw: str) -> float:
    return float(raw.replace("−", "-").replace(",", ""))


def _decimals(raw: str) -> int | None:
    plain = raw.replace("−", "-").replace(",", "")
    return None if "e" in plain else (len(plain.split(".")[1]) if "." in plain else 0)


def _pattern(fragment: str) -> re.Pattern:
    """A fragment with ``{}`` where the number stands; other digits match any number."""
    before, after = fragment.split("{}")
    parts = []
    for piece in (before, after):
        out, last = [], 0
        for m in re.finditer(QNUM, piece):
            out += [re.escape(piece[last : m.start()]), QNUM]
            last = m.end()
        out.append(re.escape(piece[last:]))
        parts.append("".join(out).replace(r"\ ", r"\s+"))
    return re.compile(parts[0] + f"({QNUM})" + parts[1])


def prose_text(nb) -> str:
    """The checked prose (Markdown cells without the answers), as the extractor sees it."""
    cells = [
        c.source
        for c in nb.cells
        if c.cell_type == "markdown" and "answers" not in c.get("metadata", {}).get("tags", [])
    ]
    return POWER.sub(_power, _strip("\n\n".join(cells)))


def output_text(nb, *, assert_cells: bool = False) -> str:
    """The chapter's stored outputs and its parameters cell (and its assert cells), as one text."""
    chunks = []
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        tags = cell.get("metadata", {}).get("tags", [])
        asserts = assert_cells and re.search(r"^\s*assert\b", cell.source, re.M)
        if "parameters" in tags or asserts:
            chunks.append(cell.source)
        for out in cell.get("outputs", []):
            if "text" in out:
                chunks.append(out["text"])
            for kind in ("text/plain", "text/markdown"):
                chunks.append(out.get("data", {}).get(kind, ""))
    return POWER.sub(_power, "\n".join(chunks))


def agrees(prose: float, decimals: int | None, quoted: float, tolerance) -> bool:
    """Does the prose number equal the quoted value at the prose's precision (or ``tolerance``)?

    ``tolerance`` None: rounding the value to the prose's decimals gives the prose number
    (powers of ten: 5 %); a float: a relative tolerance, for a number the prose rounds coarsely
    ("about 220 m") and says so.
    """
    if tolerance is not None:
        return math.isclose(prose, quoted, rel_tol=tolerance) or prose == quoted
    if decimals is None:
        return math.isclose(prose, quoted, rel_tol=0.05)
    return round(quoted, decimals) == prose or round(-quoted, decimals) == prose


def check_bindings(nb, entries, *, prose: str | None = None) -> list[str]:
    """Problems of one chapter: unbound quantities, bindings not found, values that disagree.

    ``prose``: check this text instead of the chapter's own prose (the mutation test).
    """
    prose = prose_text(nb) if prose is None else prose
    outputs = output_text(nb)
    problems, covered = [], {}
    for entry in entries:
        where = entry["prose"]
        hits = list(_pattern(where).finditer(prose))
        if len(hits) != 1:
            problems.append(f"prose fragment found {len(hits)} times (1 expected): {where!r}")
            continue
        hit = hits[0]
        covered[hit.start(1)] = where
        raw = hit.group(1)
        if "output" in entry:
            found = list(re.finditer(entry["output"], outputs))
            if len(found) != 1:
                problems.append(
                    f"output pattern found {len(found)} times (1 expected): {entry['output']!r}"
                )
                continue
            quoted = _value(found[0].group(1)) * entry.get("scale", 1)
            origin = f"the output {found[0].group(0)!r}"
        else:
            quoted, origin = float(entry["value"]), f"{entry['source']} ({entry['value']})"
        if not agrees(_value(raw), _decimals(raw), quoted, entry.get("tolerance")):
            problems.append(f"prose says {raw} in {where!r}, but {origin} gives {quoted:g}")
    for m in QUANTITY.finditer(prose):
        for group in (1, 2):
            if m.group(group) is not None and m.start(group) not in covered:
                context = " ".join(prose[max(0, m.start() - 60) : m.end() + 5].split())
                problems.append(f"unbound quantity {m.group(group)!r}: …{context}")
    return problems


def prose_numbers(markdown: str, skip_quantities: bool = True):
    """``(text, value, decimals, sentence)`` for every checked number of a Markdown cell."""
    text = _strip(markdown)
    text = POWER.sub(_power, text)
    for m in re.finditer(r"(?<![\w.])\d+(?:\.\d+)?e-?\d+|" + NUMBER.pattern, text):
        raw = m.group(0)
        before = text[max(0, m.start() - 30) : m.start()]
        after = text[m.end() : m.end() + 2]
        if skip_quantities and QUANTITY.match(text, m.start()):
            continue  # a number with a unit: bound one by one (check_bindings)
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
    text = output_text(nb, assert_cells=True)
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
    bound = path.name in json.loads(BINDINGS.read_text(encoding="utf-8"))
    for cell in nb.cells:
        if cell.cell_type != "markdown" or "answers" in cell.get("metadata", {}).get("tags", []):
            continue
        for raw, value, decimals, sentence in prose_numbers(cell.source, skip_quantities=bound):
            if not supported(value, decimals, outputs):
                found.append(f"{raw} | {sentence[:160]}")
    return found


def test_the_extractor_reads_numbers_and_skips_references():
    md = (
        "Fig. 5.13 (eq. 4.21, eqs. 4.6 / 4.30, §6.2.2; Bar-Shalom 2001) shows 0.22 s,"
        ' 1,500 samples, 10⁻⁶, 4.3 × 10⁻⁸, "5000 iterasyon" and $x = 3.5$.'
    )
    # 0.22 s and 1,500 samples carry a unit: they are bound one by one (check_bindings)
    assert [n[1] for n in prose_numbers(md)] == [1e-6, 4.3e-8]
    assert [m.group(1) for m in QUANTITY.finditer(_strip(md))] == ["0.22", "1,500"]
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


def _bindings(name: str) -> dict:
    return json.loads(BINDINGS.read_text(encoding="utf-8")).get(name, {"bound": [], "pending": []})


def _problems(nb, name: str, prose: str | None = None) -> list[str]:
    spec = _bindings(name)
    problems = check_bindings(nb, spec["bound"], prose=prose)
    pending = set(spec.get("pending", []))
    return [p for p in problems if p not in pending]


def test_the_binding_check_fails_on_a_wrong_a_missing_and_an_unbound_number():
    nb = nbformat.v4.new_notebook()
    nb.cells = [
        nbformat.v4.new_markdown_cell(
            "The noise is 1.06 mg per sample and the board is 20 mm wide."
        ),
        nbformat.v4.new_code_cell(
            "", outputs=[nbformat.v4.new_output("stream", text="σ = 1.061 mg\n")]
        ),
    ]
    bound = [{"prose": "noise is {} mg", "output": r"σ = ([\d.]+) mg"}]
    sourced = bound + [{"prose": "board is {} mm", "value": 20, "source": "datasheet"}]
    assert check_bindings(nb, sourced) == []
    assert any("unbound quantity '20'" in p for p in check_bindings(nb, bound))
    wrong = [{"prose": "noise is {} mg", "output": r"σ = ([\d.]+) mg", "scale": 2}] + sourced[1:]
    assert any("prose says 1.06" in p for p in check_bindings(nb, wrong))
    missing = [{"prose": "noise was {} mg", "output": r"σ = ([\d.]+) mg"}] + sourced[1:]
    assert any("found 0 times" in p for p in check_bindings(nb, missing))


BOUND_CHAPTERS = [p for p in CHAPTERS if p.name in json.loads(BINDINGS.read_text(encoding="utf-8"))]


@pytest.mark.parametrize("path", BOUND_CHAPTERS, ids=lambda p: p.stem)
def test_every_quantity_in_prose_is_bound_to_its_value(path):
    nb = nbformat.read(path, as_version=4)
    problems = _problems(nb, path.name)
    stale = set(_bindings(path.name).get("pending", [])) - set(
        check_bindings(nb, _bindings(path.name)["bound"])
    )
    assert not problems, f"{path.name}:\n" + "\n".join(problems)
    assert not stale, (
        f"{path.name}: bound now — remove from 'pending' in {BINDINGS.name}:\n" + "\n".join(stale)
    )


def scaled(raw: str, factor: float = 1.37) -> str:
    """``raw`` times ``factor``, written with the same number of decimals (and never unchanged)."""
    value, decimals = _value(raw), _decimals(raw)
    if decimals is None:
        text = f"{value * factor:.2e}"
    else:
        text = f"{value * factor:.{decimals}f}" if value else "1"
        if _value(text) == value:
            text = f"{value * factor:.{decimals + 2}f}"
    return text.replace("-", "−") if "−" in raw else text


@pytest.mark.parametrize("path", BOUND_CHAPTERS, ids=lambda p: p.stem)
def test_mutation_scaling_any_quantity_by_1_37_fails_the_check(path):
    # A copy of the chapter's prose with one quantity scaled, for every quantity in turn: the check
    # must report a problem for each copy (it reports none for the chapter itself, test above).
    nb = nbformat.read(path, as_version=4)
    prose = prose_text(nb)
    missed, count = [], 0
    for m in QUANTITY.finditer(prose):
        for group in (1, 2):
            if m.group(group) is None:
                continue
            count += 1
            mutated = prose[: m.start(group)] + scaled(m.group(group)) + prose[m.end(group) :]
            if not _problems(nb, path.name, prose=mutated):
                missed.append(" ".join(prose[max(0, m.start() - 60) : m.end() + 5].split()))
    assert count > 0
    assert not missed, f"{path.name}: scaling these by 1.37 went unnoticed:\n" + "\n".join(missed)


if __name__ == "__main__":  # write the baseline: python tests/test_prose_numbers.py
    BASELINE.write_text(
        json.dumps({p.name: unsupported(p) for p in CHAPTERS}, ensure_ascii=False, indent=1) + "\n",
        encoding="utf-8",
    )
