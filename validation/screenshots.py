"""Screenshots of written reports in headless Chromium: the first screen and a mode-shape figure.

    python -m validation.screenshots REPORT_DIR [REPORT_DIR ...] --out reports/screenshots

For each report folder it writes ``NAME-first-screen.png`` (the page as it opens, 1300 x 900)
and ``NAME-mode-shapes.png`` (the first mode-shape figure, scrolled into view), and fails
(exit 1) on a console error or an image the browser cannot decode. It drives the system's
Chromium (Debian's ``chromium`` package) with Playwright; no browser is downloaded.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from playwright.sync_api import ViewportSize

#: Chromium's switches for a headless run as root in a container, without network chatter.
CHROMIUM_ARGS = ("--no-sandbox", "--disable-gpu", "--disable-background-networking")
VIEWPORT: ViewportSize = {"width": 1300, "height": 900}


def chromium_path() -> str:
    """The system Chromium's executable.

    Raises
    ------
    FileNotFoundError
        With how to install it.
    """
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    raise FileNotFoundError(
        "headless Chromium was not found on PATH; install it with "
        "`apt-get install -y chromium` (as .ci/run does)"
    )


@dataclass(frozen=True)
class PageCheck:
    """What the browser saw of a report page.

    Attributes
    ----------
    problems : tuple of str
        Console errors, page errors and failed requests.
    images : int
        Images on the page.
    undecoded : tuple of str
        Alt texts of images the browser could not decode.
    shots : tuple of Path
        Screenshots written.
    """

    problems: tuple[str, ...]
    images: int
    undecoded: tuple[str, ...]
    shots: tuple[Path, ...]

    @property
    def ok(self) -> bool:
        """No problem and every image decoded."""
        return not self.problems and not self.undecoded


def capture(
    folder: Path, out: Path, *, name: str | None = None, full_page: bool = False
) -> PageCheck:
    """Open ``folder/index.html`` and write its screenshots into ``out``.

    Parameters
    ----------
    folder : Path
        A report folder.
    out : Path
        Where the PNG files go.
    name : str, optional
        File name stem (default: the folder's name).
    full_page : bool
        Also write ``NAME-full.png``, the whole page.
    """
    from playwright.sync_api import sync_playwright

    out.mkdir(parents=True, exist_ok=True)
    stem = name or folder.name
    problems: list[str] = []
    shots: list[Path] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=chromium_path(), headless=True, args=list(CHROMIUM_ARGS)
        )
        try:
            page = browser.new_page(viewport=VIEWPORT)
            page.on(
                "console",
                lambda m: (
                    problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None
                ),
            )
            page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
            page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url}"))
            page.goto((folder / "index.html").resolve().as_uri(), wait_until="load")
            images = page.eval_on_selector_all(
                "img", "els => els.map(e => ({alt: e.alt, ok: e.complete && e.naturalWidth > 0}))"
            )
            first = out / f"{stem}-first-screen.png"
            page.screenshot(path=str(first))
            shots.append(first)
            figure = page.query_selector("figure[id^='fig-shapes_']")
            if figure is not None:
                figure.scroll_into_view_if_needed()
                shot = out / f"{stem}-mode-shapes.png"
                figure.screenshot(path=str(shot))
                shots.append(shot)
            if full_page:
                shot = out / f"{stem}-full.png"
                page.screenshot(path=str(shot), full_page=True)
                shots.append(shot)
        finally:
            browser.close()
    return PageCheck(
        problems=tuple(problems),
        images=len(images),
        undecoded=tuple(i["alt"] for i in images if not i["ok"]),
        shots=tuple(shots),
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Screenshots of every report folder given; exit 1 if a page has a problem."""
    parser = argparse.ArgumentParser(prog="python -m validation.screenshots")
    parser.add_argument("folders", nargs="+", type=Path, help="report folders")
    parser.add_argument("--out", type=Path, default=Path("reports/screenshots"))
    parser.add_argument("--full-page", action="store_true")
    args = parser.parse_args(argv)
    status = 0
    for folder in args.folders:
        check = capture(folder, args.out, full_page=args.full_page)
        for problem in (*check.problems, *(f"image not decoded: {a}" for a in check.undecoded)):
            print(f"{folder}: {problem}", file=sys.stderr)
            status = 1
        for shot in check.shots:
            print(shot)
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
