"""The report typeset with ReportLab's platypus: a title page, contents, numbered sections, ruled
tables, vector figures with numbered captions, "page n of N", embedded fonts, A4 or US letter.

Why ReportLab: it is the maintained Python library made for laying out documents (flowing text,
tables that split across pages with their header repeated, a table of contents, PDF outlines),
it embeds TrueType subsets, and with ``invariant`` its output is byte-identical for identical
inputs. matplotlib's figures go in as vector drawings (SVG read by svglib), not pictures.
"""
from __future__ import annotations

import io
import math
import os
import re
from pathlib import Path

from reportlab.lib import colors
from reportlab.lib.pagesizes import A4, letter
from reportlab.lib.styles import ParagraphStyle
from reportlab.lib.units import mm
from reportlab.pdfbase import pdfmetrics
from reportlab.pdfbase.ttfonts import TTFont
from reportlab.pdfgen import canvas as rl_canvas
from reportlab.platypus import (
    BaseDocTemplate,
    CondPageBreak,
    Flowable,
    Frame,
    KeepTogether,
    PageBreak,
    PageTemplate,
    Paragraph,
    Spacer,
    Table,
    TableStyle,
)
from reportlab.platypus.tableofcontents import TableOfContents

from olident.errors import ParameterError

PAPERS = {"a4": A4, "letter": letter}
MARGIN = 15 * mm            # nothing is drawn closer to the paper's edge than this
FRAME = {"left": 20 * mm, "right": 20 * mm, "top": 22 * mm, "bottom": 24 * mm}
FONT = "DejaVuSans"         # matplotlib's own font: Greek letters, units and ± render everywhere


def _fonts() -> None:
    if FONT in pdfmetrics.getRegisteredFontNames():
        return
    import matplotlib
    from reportlab.lib.fonts import addMapping
    ttf = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
    for name, file, bold, italic in ((FONT, "DejaVuSans.ttf", 0, 0), (FONT + "-Bold", "DejaVuSans-Bold.ttf", 1, 0),
                                     (FONT + "-Oblique", "DejaVuSans-Oblique.ttf", 0, 1),
                                     (FONT + "-BoldOblique", "DejaVuSans-BoldOblique.ttf", 1, 1)):
        pdfmetrics.registerFont(TTFont(name, str(ttf / file)))
        addMapping(FONT, bold, italic, name)


def styles() -> dict:
    _fonts()
    base = ParagraphStyle("body", fontName=FONT, bulletFontName=FONT, fontSize=9.5, leading=12.5, spaceAfter=5)
    return {
        "body": base,
        "small": ParagraphStyle("small", parent=base, fontSize=8, leading=10, spaceAfter=3),
        "cell": ParagraphStyle("cell", parent=base, fontSize=7.6, leading=9.2, spaceAfter=0),
        "head": ParagraphStyle("head", parent=base, fontName=FONT + "-Bold", fontSize=7.6, leading=9.2, spaceAfter=0),
        "caption": ParagraphStyle("caption", parent=base, fontSize=8.2, leading=10.4, spaceBefore=3, spaceAfter=10,
                                  textColor=colors.HexColor("#333333")),
        "title": ParagraphStyle("title", parent=base, fontName=FONT + "-Bold", fontSize=20, leading=25, spaceAfter=8),
        "subtitle": ParagraphStyle("subtitle", parent=base, fontSize=12, leading=16, spaceAfter=18),
        "h1": ParagraphStyle("h1", parent=base, fontName=FONT + "-Bold", fontSize=14, leading=18, spaceBefore=4,
                             spaceAfter=8, keepWithNext=1),   # never alone at the foot of a page
        "h2": ParagraphStyle("h2", parent=base, fontName=FONT + "-Bold", fontSize=11, leading=14, spaceBefore=8,
                             spaceAfter=5, keepWithNext=1),
        "verdict": ParagraphStyle("verdict", parent=base, leftIndent=10, bulletIndent=0, spaceAfter=4),
    }


def drawable(text: str) -> str | None:
    """The first character of ``text`` the report's font has no glyph for, or None."""
    _fonts()
    face = pdfmetrics.getFont(FONT).face
    for ch in text:
        if ord(ch) >= 32 and ord(ch) not in face.charToGlyph:
            return ch
    return None


def esc(text) -> str:
    """Plain text for a Paragraph (which reads a little XML)."""
    return str(text).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


class _NumberedCanvas(rl_canvas.Canvas):
    """Holds every page back until the end so that each can say "page n of N"."""

    header = ""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._held = []

    def showPage(self):
        self._held.append(dict(self.__dict__))
        self._startPage()

    def save(self):
        n = len(self._held)
        for state in self._held:
            self.__dict__.update(state)
            self._furniture(n)
            super().showPage()
        super().save()

    def _furniture(self, total: int) -> None:
        w, h = self._pagesize
        self.saveState()
        self.setFont(FONT, 7.5)
        self.setFillColor(colors.HexColor("#555555"))
        page = self._pageNumber
        self.drawRightString(w - FRAME["right"], MARGIN + 2.5 * mm, f"page {page} of {total}")
        if page > 1:
            room = w - FRAME["left"] - FRAME["right"] - pdfmetrics.stringWidth("page 0000 of 0000", FONT, 7.5) - 6 * mm
            text = self.header
            while text and pdfmetrics.stringWidth(text, FONT, 7.5) > room:
                text = text[:-2] + "…" if not text.endswith("…") else text[:-2] + "…"
            self.drawString(FRAME["left"], MARGIN + 2.5 * mm, text)
            self.setStrokeColor(colors.HexColor("#999999"))
            self.setLineWidth(0.4)
            self.line(FRAME["left"], MARGIN + 6 * mm, w - FRAME["right"], MARGIN + 6 * mm)
        self.restoreState()


class _Doc(BaseDocTemplate):
    def __init__(self, out, pagesize, title):
        super().__init__(str(out), pagesize=pagesize, title=title, author="olident", creator="olident",
                         subject="overhead-line robot: line identification, coupled model, experiment",
                         invariant=int(source_date() is not None),   # fixed dates and IDs: reproducible bytes
                         initialFontName=FONT,   # else every page names Helvetica, unembedded
                         leftMargin=FRAME["left"], rightMargin=FRAME["right"],
                         topMargin=FRAME["top"], bottomMargin=FRAME["bottom"])
        frame = Frame(self.leftMargin, self.bottomMargin, self.width, self.height, id="body",
                      leftPadding=0, rightPadding=0, topPadding=0, bottomPadding=0)
        self.addPageTemplates([PageTemplate(id="page", frames=[frame])])
        self._keys = 0

    def beforeDocument(self):
        self._keys = 0   # the same keys on every pass, or the contents never settle

    def afterFlowable(self, flowable):
        mark = getattr(flowable, "_outline", None)
        if mark is None:
            return
        level, text = mark
        key = f"section-{self._keys}"
        self._keys += 1
        self.canv.bookmarkPage(key)
        self.canv.addOutlineEntry(text, key, level=level, closed=False)
        self.notify("TOCEntry", (level, text, self.page, key))


class Figure(Flowable):
    """A matplotlib figure, kept as the vector PDF matplotlib writes, scaled to a width.

    ReportLab cannot place a PDF page, so the flowable only reserves the space and records where
    it landed; ``place_figures`` then lays matplotlib's page there with pypdf (text stays text,
    fonts embedded). Converting through SVG (svglib) was 20× slower on figures with many markers.
    """

    MIN_SHRINK = 0.6   # a figure may shrink to 60 % of its size to end a page rather than leave it half empty

    def __init__(self, fig, width: float, max_height: float, placements: list, reserve: float = 0.0):
        super().__init__()
        self.fig = fig
        w_in, h_in = fig.get_size_inches()
        self.fig_w, self.fig_h = 72.0 * w_in, 72.0 * h_in
        self.full_scale = min(width / self.fig_w, max_height / self.fig_h)
        self.scale = self.full_scale
        self.width, self.height = self.fig_w * self.scale, self.fig_h * self.scale
        self.placements = placements
        self.reserve = reserve      # the caption's height below it

    def wrap(self, aw, ah):
        # at its full size when it fits; smaller (never below MIN_SHRINK) when that lets it and its
        # caption end the page instead of moving to the next one and leaving this one half empty
        self.scale = self.full_scale
        room = ah - self.reserve
        full = self.fig_h * self.full_scale
        if full > room >= self.MIN_SHRINK * full:
            self.scale = self.full_scale * room / full
        self.width, self.height = self.fig_w * self.scale, self.fig_h * self.scale
        return self.width, self.height

    def draw(self):
        x, y = self.canv.absolutePosition(0, 0)
        self.placements.append((self.canv.getPageNumber(), x, y, self, self.scale))


class FigureBlock(Flowable):
    """A ``Figure`` and its caption as one flowable, which knows the room left on the page.

    A KeepTogether measures its content against an unbounded height, so a figure inside one can
    never shrink to end a page; this block is given the page's real remaining height and passes it
    on (the figure shrinks to at most ``Figure.MIN_SHRINK`` of its size so that it and its caption
    fit, else the block moves to the next page whole)."""

    def __init__(self, figure: Figure, caption: Paragraph):
        super().__init__()
        self.figure, self.caption = figure, caption

    def _caption_height(self, aw, ah) -> float:
        return self.caption.wrap(aw, ah)[1] + self.caption.getSpaceBefore()

    def min_height(self, aw) -> float:
        return Figure.MIN_SHRINK * self.figure.fig_h * self.figure.full_scale + self._caption_height(aw, 1e6)

    def wrap(self, aw, ah):
        ch = self._caption_height(aw, ah)
        self.figure.reserve = ch
        _, fh = self.figure.wrap(aw, ah)
        self.width, self.height, self._ch = aw, fh + ch, ch
        return self.width, self.height

    def getSpaceAfter(self):
        return self.caption.getSpaceAfter()

    def draw(self):
        self.figure.drawOn(self.canv, (self.width - self.figure.width) / 2, self._ch)
        self.caption.drawOn(self.canv, 0, 0)


def place_figures(out: Path, placements: list) -> None:
    """Lay each figure's PDF page onto the page and position its flowable recorded.

    The figures are written as the pages of one matplotlib PDF, so each font is subset and
    embedded once for all of them (TrueType, Type 42: what journals' PDF checks accept).
    """
    import matplotlib
    from matplotlib.backends.backend_pdf import PdfPages
    from pypdf import PdfReader, PdfWriter, Transformation
    if not placements:
        return
    buf = io.BytesIO()
    with matplotlib.rc_context({"pdf.fonttype": 42}), \
            PdfPages(buf, metadata={"CreationDate": None, "ModDate": None, "Creator": None, "Producer": None}) as pages:
        for _, _, _, fig, _ in placements:
            pages.savefig(fig.fig)
    figures = PdfReader(buf)
    writer = PdfWriter(clone_from=PdfReader(str(out)))
    for i, (page, x, y, _, scale) in enumerate(placements):   # the scale it was drawn at
        writer.pages[page - 1].merge_transformed_page(figures.pages[i], Transformation().scale(scale).translate(x, y))
    tmp = out.with_name(out.name + ".part")
    with open(tmp, "wb") as fh:
        writer.write(fh)
    os.replace(tmp, out)


class Writer:
    """Builds the story: numbered headings, tables and figures with numbered captions."""

    def __init__(self, pagesize, header: str):
        self.st = styles()
        self.pagesize = pagesize
        self.width = pagesize[0] - FRAME["left"] - FRAME["right"]
        self.height = pagesize[1] - FRAME["top"] - FRAME["bottom"]
        self.story: list = []
        self.header = header
        self.section = 0
        self.sub = 0
        self.tables = 0
        self.figures = 0
        self.outline: list[str] = []
        self.placements: list = []
        self._lead: list = []        # headings waiting for the item they head

    # -- text --------------------------------------------------------------------------------------
    def heading(self, text: str, level: int = 0, number: str | None = None) -> None:
        if level == 0:
            self.section += 1
            self.sub = 0
            label = f"{number or self.section}  {text}"
            self.story.append(CondPageBreak(self.height * 0.25))
        else:
            self.sub += 1
            label = f"{number or self.section}.{self.sub}  {text}"
            self.story.append(CondPageBreak(50 * mm))
        p = Paragraph(esc(label), self.st["h1" if level == 0 else "h2"])
        p._outline = (level, label)
        self.outline.append(label)
        # kept with what follows it (ReportLab's keepWithNext does not reach into the KeepTogether
        # of a table or figure, so a heading could end a page alone): it waits for the next item
        self._lead.append(p)

    def _emit(self, items: list, together: bool = True) -> None:
        """Add ``items`` to the story, kept on one page when ``together``, with any heading waiting."""
        if self._lead:
            items, together, self._lead = self._lead + items, True, []
        if together and len(items) > 1:
            self.story.append(KeepTogether(items))
        else:
            self.story += items

    def para(self, text: str, style: str = "body", markup: bool = False) -> None:
        self._emit([Paragraph(text if markup else esc(text), self.st[style])])

    def bullets(self, items: list[str], style: str = "body") -> None:
        for it in items:
            self._emit([Paragraph(esc(it), self.st[style], bulletText="•")])

    def space(self, h_mm: float = 3) -> None:
        if not self._lead:
            self.story.append(Spacer(1, h_mm * mm))

    def page_break(self) -> None:
        self._emit([])
        self.story.append(PageBreak())

    # -- tables ------------------------------------------------------------------------------------
    def table(self, header: list[str] | None, rows: list[list], caption: str, widths: list[float] | None = None,
              numeric: list[bool] | None = None) -> int:
        """A ruled table (no header row when ``header`` is None); ``numeric`` columns are
        right-aligned (each formatted to one number of decimals, so the decimal points line up),
        the others wrap."""
        self.tables += 1
        n = len(header) if header else len(rows[0])
        numeric = numeric or [False] * n
        widths = widths or [1.0] * n
        total = sum(widths)
        col = [self.width * w / total for w in widths]
        data = []
        if header:
            data.append([Paragraph(esc(h), ParagraphStyle("hr", parent=self.st["head"], alignment=2 if numeric[i] else 0))
                         for i, h in enumerate(header)])
        first = len(data)
        for r in uniform_columns(rows, numeric):
            data.append([esc(v) if numeric[i] else Paragraph(esc(v), self.st["cell"]) for i, v in enumerate(r)])
        t = Table(data, colWidths=col, repeatRows=first, hAlign="LEFT")
        style = [("FONT", (0, 0), (-1, -1), FONT, 7.6), ("VALIGN", (0, 0), (-1, -1), "TOP"),
                 ("LINEABOVE", (0, 0), (-1, 0), 0.9, colors.black), ("LINEBELOW", (0, -1), (-1, -1), 0.9, colors.black),
                 ("TOPPADDING", (0, 0), (-1, -1), 1.6), ("BOTTOMPADDING", (0, 0), (-1, -1), 1.6),
                 ("LEFTPADDING", (0, 0), (-1, -1), 3), ("RIGHTPADDING", (0, 0), (-1, -1), 3)]
        if header:
            style.append(("LINEBELOW", (0, 0), (-1, 0), 0.5, colors.black))
        style += [("ALIGN", (i, first), (i, -1), "RIGHT") for i in range(n) if numeric[i]]
        t.setStyle(TableStyle(style))
        cap = Paragraph(f"<b>Table {self.tables}.</b> {esc(caption)}", self.st["caption"])
        # a long table splits across pages, its header repeated
        self._emit([cap, t], together=len(rows) < 25)
        self.space(2)
        return self.tables

    # -- figures -----------------------------------------------------------------------------------
    def figure(self, fig, caption: str, height_frac: float = 0.55) -> int:
        self.figures += 1
        cap = Paragraph(f"<b>Figure {self.figures}.</b> {esc(caption)}", self.st["caption"])
        block = FigureBlock(Figure(fig, self.width, self.height * height_frac, self.placements), cap)
        if self._lead:   # the heading where the block, shrunk if need be, fits below it
            lead_h = sum(p.wrap(self.width, self.height)[1] + p.getSpaceBefore() + p.getSpaceAfter()
                         for p in self._lead)
            self.story.append(CondPageBreak(lead_h + block.min_height(self.width)))
            for p in self._lead:   # ReportLab would bind it to the block in a KeepTogether, which cannot shrink it
                p.keepWithNext = 0
            self.story += self._lead
            self._lead = []
        self.story.append(block)
        return self.figures

    def contents(self) -> None:
        self._emit([])
        toc = TableOfContents()
        toc.levelStyles = [ParagraphStyle("toc0", parent=self.st["body"], fontName=FONT + "-Bold", fontSize=10,
                                          leftIndent=0, firstLineIndent=0, spaceBefore=4, leading=13),
                           ParagraphStyle("toc1", parent=self.st["body"], fontSize=9, leftIndent=14,
                                          firstLineIndent=0, leading=11.5, spaceAfter=0)]
        toc.dotsMinLevel = 0
        self.story.append(CondPageBreak(70 * mm))
        toc.tableStyle = TableStyle([("FONT", (0, 0), (-1, -1), FONT, 9), ("VALIGN", (0, 0), (-1, -1), "TOP"),
                                     ("RIGHTPADDING", (0, 0), (-1, -1), 0), ("LEFTPADDING", (0, 0), (-1, -1), 0)])
        self.story.append(Paragraph("Contents", self.st["h1"]))
        self.story.append(toc)

    def build(self, out: Path, title: str) -> int:
        """Write the PDF; returns its page count."""
        if self._lead:                     # a heading with nothing after it still appears
            self.story += self._lead
            self._lead = []
        doc = _Doc(out, self.pagesize, title)
        header = self.header

        class Canvas(_NumberedCanvas):
            pass
        Canvas.header = header
        pages = []

        class Counting(Canvas):
            def save(self):
                pages.append(len(self._held))
                super().save()
        passes = []

        def new_pass():   # only the last pass's positions count
            self.placements.clear()
            passes.append(1)
        doc.beforeDocument = lambda: (setattr(doc, "_keys", 0), new_pass())
        out = Path(out)
        part = out.with_name(f".{out.name}.part")   # an earlier report stays whole until this one is
        doc.filename = str(part)
        try:
            doc.multiBuild(self.story, canvasmaker=Counting)
            place_figures(part, self.placements)
            os.chmod(part, 0o644)
            os.replace(part, out)
        finally:
            if part.exists():
                part.unlink()
        return pages[-1]


class Num(str):
    """A table cell's number as text, keeping its value and decimals so that ``Writer.table`` can
    give its whole column one format."""
    value: float
    decimals: int


MAX_FIXED_DECIMALS = 6   # a column needing more (or holding a value ≥ 10⁷) is all in e-notation


def _fixed_decimals(v: float, decimals: int) -> int:
    """Decimals that show ``v`` to at least two significant digits, ``decimals`` at least."""
    if v == 0 or abs(v) >= 0.5 * 10.0 ** -decimals:
        return decimals
    return max(decimals, 1 - math.floor(math.log10(abs(v))))


def number(v, decimals: int) -> str:
    """A number to fixed decimals (the table's column alignment relies on it); "—" for none. Beyond
    what fixed decimals can show (≥ 10⁷, or below 10⁻⁶) in e-notation; a small value gets the
    decimals that show it to two significant digits."""
    if v is None or (isinstance(v, float) and v != v):
        return "—"
    d = _fixed_decimals(v, decimals)
    return number_cell(f"{v:.3e}" if abs(v) >= 1e7 or d > MAX_FIXED_DECIMALS else f"{v:.{d}f}", float(v), decimals)


def uniform_columns(rows: list[list], numeric: list[bool]) -> list[list]:
    """Every numeric column in one format: fixed decimals, or e-notation for all its numbers when
    any of them needs it (no ``0.02`` above ``3.665e-03``)."""
    rows = [list(r) for r in rows]
    for i, is_num in enumerate(numeric):
        cells = [r[i] for r in rows if is_num and i < len(r) and isinstance(r[i], Num)]
        if not cells:
            continue
        finite = [c for c in cells if math.isfinite(c.value)]
        sci = any(abs(c.value) >= 1e7 or _fixed_decimals(c.value, c.decimals) > MAX_FIXED_DECIMALS for c in finite)
        # cells asked for the same decimals (one quantity down the column) share the most any needs,
        # so that their decimal points line up; a column of several quantities keeps each one's
        shared: dict[int, int] = {}
        for c in finite:
            shared[c.decimals] = max(shared.get(c.decimals, 0), _fixed_decimals(c.value, c.decimals))
        for r in rows:
            c = r[i] if i < len(r) else None
            if isinstance(c, Num) and math.isfinite(c.value):
                text = f"{c.value:.3e}" if sci else f"{c.value:.{shared[c.decimals]}f}"
                r[i] = number_cell(text, c.value, c.decimals)
    return rows


def number_cell(text: str, value: float, decimals: int) -> Num:
    cell = Num(text)
    cell.value, cell.decimals = value, decimals
    return cell


def decimals_for(uncertainty, default: int) -> int:
    """Decimals that show an uncertainty to two significant digits (and the value to match)."""
    import math
    try:
        u = float(uncertainty)
    except (TypeError, ValueError):
        return default
    if not math.isfinite(u) or u <= 0:
        return default
    return int(min(10, max(0, 1 - math.floor(math.log10(u)))))


def kind_of_warning(text: str) -> str:
    """Warnings that differ only in their numbers are one kind."""
    return re.sub(r"[-+]?\d[\d.,]*(e[-+]?\d+)?", "#", text)


def source_date() -> str | None:
    """SOURCE_DATE_EPOCH as a date, when set (reproducible builds); None when not set."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    if not epoch:
        return None
    if not epoch.isdigit():
        raise ParameterError(f"SOURCE_DATE_EPOCH must be whole seconds since 1970-01-01 UTC, not {epoch!r}")
    from datetime import datetime, timezone
    return datetime.fromtimestamp(int(epoch), tz=timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
