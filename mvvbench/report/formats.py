"""Render a ``tables.Table`` as Markdown or LaTeX, and flat records as CSV.

Missing cells are ``—`` in Markdown, ``---`` in LaTeX and empty in CSV; not-applicable cells
are ``n/a`` everywhere. Each marker that occurs gets a footnote under the table.
"""

from __future__ import annotations

import csv
import io
from itertools import groupby

from mvvbench.report.tables import MISSING, NOT_APPLICABLE, Marker, Table, Value

MARKDOWN_MARKS = {MISSING: "—", NOT_APPLICABLE: "n/a"}
PLUS_MINUS = {False: "±", True: r"$\pm$"}  # Markdown, LaTeX
LATEX_MARKS = {MISSING: "---", NOT_APPLICABLE: "n/a"}
MARKER_NOTES = {
    MISSING: "no FINISHED run of this cell (or the run lacks this metric) in the tracked store: missing, not filled in.",
    NOT_APPLICABLE: "not applicable (REG regresses joint positions only, so it has no angle error; "
    "predictive variance exists for the GP variants only, training figures for the networks only).",
}
_LATEX_SPECIALS = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
}


def latex_escape(text: str) -> str:
    """Escape LaTeX's special characters in plain text."""
    return "".join(_LATEX_SPECIALS.get(ch, ch) for ch in text)


def format_value(value: Value, number_format: str | None, marks: dict[Marker, str]) -> str:
    """One cell's text: floats through ``number_format``, markers through ``marks``."""
    if isinstance(value, Marker):
        return marks[value]
    if isinstance(value, float) and number_format:
        text = format(value, number_format)
        half_width = getattr(value, "half_width", float("nan"))
        if half_width == half_width:  # an Estimate over folds (report.folds) with an interval
            text += f" {PLUS_MINUS[marks is LATEX_MARKS]} {format(half_width, number_format)}"
        return text
    return str(value)


def to_markdown(table: Table, *, label: str, heading: str = "##") -> str:
    """GitHub-flavoured Markdown: a heading, the label (if any), the table and its footnotes."""
    header = [c.md for c in table.columns]
    align = [":---" if c.align == "l" else "---:" for c in table.columns]
    lines = [f"{heading} {table.title}", ""] + ([label, ""] if label else [])
    lines += ["| " + " | ".join(header) + " |", "| " + " | ".join(align) + " |"]
    for row in table.rows:
        cells = [format_value(v, c.number_format, MARKDOWN_MARKS) for v, c in zip(row, table.columns, strict=True)]
        lines.append("| " + " | ".join(cell.replace("|", r"\|") for cell in cells) + " |")
    lines.append("")
    lines += [f"- **{MARKDOWN_MARKS[m]}** {MARKER_NOTES[m]}" for m in (MISSING, NOT_APPLICABLE) if m in table.markers()]
    lines += [f"- {note}" for note in table.notes]
    return "\n".join(lines) + "\n"


def to_latex(table: Table, *, label_lines: list[str]) -> str:
    """A ``table`` float with a booktabs ``tabular`` (needs ``\\usepackage{booktabs}``)."""
    spec = "".join(c.align for c in table.columns)
    out = [f"% {line}" for line in label_lines]
    out += [r"% Requires \usepackage{booktabs}.", r"\begin{table}[t]", r"\centering", f"\\caption{{{latex_escape(table.title)}}}"]
    out += [f"\\label{{tab:{table.name.replace('_', '-')}}}", f"\\begin{{tabular}}{{{spec}}}", r"\toprule"]
    if any(c.group for c in table.columns):
        spans, rules, start = [], [], 1
        for group, members in groupby(table.columns, key=lambda c: c.group):
            width = len(list(members))
            spans.append(f"\\multicolumn{{{width}}}{{c}}{{{group}}}" if group else " & ".join([""] * width))
            if group:
                rules.append(f"\\cmidrule(lr){{{start}-{start + width - 1}}}")
            start += width
        out += [" & ".join(spans) + r" \\", " ".join(rules)]
    out.append(" & ".join(c.tex for c in table.columns) + r" \\")
    out.append(r"\midrule")
    for row in table.rows:
        texts = [
            format_value(v, c.number_format, LATEX_MARKS) if isinstance(v, Marker | float) else latex_escape(str(v))
            for v, c in zip(row, table.columns, strict=True)
        ]
        out.append(" & ".join(texts) + r" \\")
    out += [r"\bottomrule", r"\end{tabular}"]
    notes = [f"{LATEX_MARKS[m]}: {latex_escape(MARKER_NOTES[m])}" for m in (MISSING, NOT_APPLICABLE) if m in table.markers()]
    notes += [latex_escape(note) for note in table.notes]
    if notes:
        out += [r"\par\smallskip", r"{\footnotesize " + r" \\ ".join(notes) + "}"]
    out.append(r"\end{table}")
    return "\n".join(out) + "\n"


def to_csv(records: list[dict[str, object]]) -> str:
    """Flat records as CSV: full-precision floats, missing values empty, not-applicable ``n/a``."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(records[0]) if records else [], lineterminator="\n")
    writer.writeheader()
    for record in records:
        writer.writerow(
            {
                k: ("" if v is MISSING or v is None else "n/a" if v is NOT_APPLICABLE else repr(v) if isinstance(v, float) else v)
                for k, v in record.items()
            }
        )
    return buffer.getvalue()
