"""Render two pages of the demo's PDF as PNGs for the docs: the summary and the experiment's figure.

Run by hand after a change to the report's layout (``pip install '.[docs]'`` brings pypdfium2):

    olident demo --out /tmp/demo.pdf --work /tmp/demo-work
    python docs/render_report_pages.py /tmp/demo.pdf

It writes ``docs/img/report-summary.png`` and ``docs/img/report-figure.png``.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pypdfium2 as pdfium
from pypdf import PdfReader

PAGES = {"report-summary.png": "1  Summary", "report-figure.png": "Measured (solid) and modelled (dashed)"}


def main() -> None:
    pdf = Path(sys.argv[1])
    texts = [p.extract_text() for p in PdfReader(pdf).pages]
    doc = pdfium.PdfDocument(pdf)
    out = Path(__file__).parent / "img"
    out.mkdir(exist_ok=True)
    for name, needle in PAGES.items():
        i = next(i for i, t in enumerate(texts) if i > 0 and needle.replace("  ", " ") in t.replace("  ", " "))  # not the contents
        doc[i].render(scale=1.4).to_pil().convert("RGB").quantize(colors=64).save(out / name, optimize=True)
        print(f"{out / name}: page {i + 1}")


if __name__ == "__main__":
    main()
