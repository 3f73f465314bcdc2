#!/usr/bin/env python3
"""Check every relative link and anchor of a built mdBook: each `href` and `src` of every HTML
page that is not an external URL must name a file of the build, and its `#fragment` an `id` (or
`name`) of that page. Exits 1 listing what is broken.

    python3 docs/book/tools/check_links.py BUILT_BOOK_DIR [MARKDOWN_FILE...]

Each MARKDOWN_FILE given too (the README, which links into the book's sources) must link only
to files that exist beside it in the tree.
"""

from __future__ import annotations

import re
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit


class Page(HTMLParser):
    """The ids and the links of one HTML page."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.links: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for k, v in attrs:
            if v is None:
                continue
            if k in ("id", "name"):
                self.ids.add(v)
            elif k in ("href", "src") and not (tag == "link" and k == "href" and v.endswith(".css")):
                self.links.append(v)


def parse(path: Path) -> Page:
    p = Page()
    p.feed(path.read_text(encoding="utf-8", errors="replace"))
    return p


def markdown_links(md: Path) -> list[str]:
    """The relative links of a Markdown file (outside code blocks) whose target is missing."""
    broken, code = [], False
    for n, line in enumerate(md.read_text(encoding="utf-8").splitlines(), 1):
        if line.startswith("```"):
            code = not code
        if code:
            continue
        for target in re.findall(r"\]\(([^)\s]+)\)", line):
            url = urlsplit(target)
            if url.scheme or url.netloc or not url.path:
                continue
            if not (md.parent / unquote(url.path)).exists():
                broken.append(f"{md}:{n}: {target} (no such file)")
    return broken


def main() -> int:
    if len(sys.argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    root = Path(sys.argv[1]).resolve()
    # 404.html is served from any folder, with `<base href="/">`: its links are the site root's.
    pages = {p: parse(p) for p in sorted(root.rglob("*.html")) if p.name != "404.html"}
    if not pages:
        print(f"no HTML pages under {root}", file=sys.stderr)
        return 1
    broken: list[str] = [b for md in sys.argv[2:] for b in markdown_links(Path(md))]
    checked = 0
    for path, page in pages.items():
        for link in page.links:
            url = urlsplit(link)
            if url.scheme or url.netloc or link.startswith(("mailto:", "javascript:", "data:")):
                continue
            checked += 1
            target = path if not url.path else (path.parent / unquote(url.path)).resolve()
            if target.is_dir():
                target = target / "index.html"
            where = f"{path.relative_to(root)}: {link}"
            if not target.exists() or not str(target).startswith(str(root)):
                broken.append(f"{where} (no file {target})")
                continue
            if url.fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else parse(target).ids
                if unquote(url.fragment) not in ids:
                    broken.append(f"{where} (no anchor #{url.fragment} in {target.relative_to(root)})")
    if broken:
        print(f"{len(broken)} broken link(s) of {checked}:", file=sys.stderr)
        for b in broken:
            print("  " + b, file=sys.stderr)
        return 1
    extra = f", and every relative link of {', '.join(sys.argv[2:])}" if sys.argv[2:] else ""
    print(f"{checked} relative links and anchors in {len(pages)} pages: all resolve{extra}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
