"""Check the built documentation site: internal links resolve, nothing loads from outside.

    python docs/tools/check_site.py docs/_build/html

Every ``href`` and ``src`` of every HTML page that points inside the site
must name a file that exists, and a ``#fragment`` on a page of the site an
``id`` (or ``name``) on that page. Scripts, style sheets, fonts, icons and
images must all come from the site itself: an ``http(s)://`` or ``//``
address in a ``<script src>``, ``<link href>`` (other than a plain
hyperlink relation), ``<img src>``, ``<source>``, ``<iframe>`` or in a style
sheet's ``url(...)`` / ``@import`` is an error, since the machines that
build and test the docs reach no web. Ordinary hyperlinks (``<a href>``)
to other sites are allowed and not followed. Prints one line per problem
and a summary; exits 1 if there was any.
"""

from __future__ import annotations

import re
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

EXTERNAL = re.compile(r"^(?:[a-z][a-z0-9+.-]*:)?//", re.I)
# <link rel=...> relations that are hyperlinks, not assets the page loads.
LINK_RELATIONS = {"next", "prev", "index", "search", "canonical", "author", "license", "help", "alternate", "top",
                  "up", "first", "last", "copyright"}
CSS_URL = re.compile(r"""url\(\s*['"]?([^'")]+)['"]?\s*\)|@import\s+['"]([^'"]+)['"]""", re.I)


class Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.refs: list[tuple[str, str, str]] = []  # (tag, attribute, value)
        self.styles: list[str] = []
        self._in_style = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        for key in ("id", "name"):
            if key in a and (key == "id" or tag == "a"):
                self.ids.add(a[key])
        if tag == "link":
            rels = set(a.get("rel", "").lower().split())
            kind = "hyperlink" if rels and rels <= LINK_RELATIONS else "asset"
            if "href" in a:
                self.refs.append((f"link:{kind}", "href", a["href"]))
        elif tag == "a" and "href" in a:
            self.refs.append(("a", "href", a["href"]))
        for key in ("src", "srcset", "poster", "data"):
            if key in a and tag != "a":
                values = [part.split()[0] for part in a[key].split(",") if part.strip()] if key == "srcset" else [a[key]]
                self.refs += [(tag, key, v) for v in values]
        if "style" in a:
            self.styles.append(a["style"])
        self._in_style = tag == "style"

    def handle_endtag(self, tag: str) -> None:
        self._in_style = False

    def handle_data(self, data: str) -> None:
        if self._in_style:
            self.styles.append(data)


def check(root: Path) -> list[str]:
    root = root.resolve()
    problems: list[str] = []
    pages: dict[Path, Page] = {}
    for path in sorted(root.rglob("*.html")):
        if path.relative_to(root).parts[0] == "_static":
            continue  # templates a theme ships beside its assets, not pages
        page = Page()
        page.feed(path.read_text(encoding="utf-8", errors="replace"))
        pages[path] = page
    if not pages:
        return [f"{root}: no HTML pages (was the site built?)"]
    links = 0
    for path, page in pages.items():
        where = path.relative_to(root)
        for tag, attr, value in page.refs:
            value = value.strip()
            if not value or value.startswith(("mailto:", "javascript:", "data:", "tel:")):
                continue
            if EXTERNAL.match(value):
                if tag != "a" and tag != "link:hyperlink":
                    problems.append(f"{where}: <{tag.split(':')[0]} {attr}={value!r}> loads from outside the site")
                continue
            parts = urlsplit(value)
            if parts.scheme:
                problems.append(f"{where}: <{tag} {attr}={value!r}>: unexpected scheme {parts.scheme!r}")
                continue
            links += 1
            target = path if not parts.path else (path.parent / unquote(parts.path)).resolve()
            if parts.path.endswith("/") or target.is_dir():
                target = target / "index.html"
            if root not in target.parents and target != root:
                problems.append(f"{where}: {value!r} points outside the site")
                continue
            if not target.is_file():
                problems.append(f"{where}: broken {tag.split(':')[0]} {attr} {value!r} (no {target.relative_to(root)})")
                continue
            fragment = unquote(parts.fragment)
            if fragment and target.suffix == ".html" and target in pages and fragment not in pages[target].ids:
                problems.append(f"{where}: {value!r}: no id {fragment!r} in {target.relative_to(root)}")
        for css in page.styles:
            problems += _css(css, f"{where} (inline style)")
    for css_path in sorted(root.rglob("*.css")):
        problems += _css(css_path.read_text(encoding="utf-8", errors="replace"), str(css_path.relative_to(root)),
                         css_path)
    print(f"check_site: {len(pages)} pages, {links} internal links and assets checked, {len(problems)} problems")
    return problems


def _css(text: str, where: str, path: Path | None = None) -> list[str]:
    problems = []
    for m in CSS_URL.finditer(text):
        url = (m.group(1) or m.group(2)).strip()
        if url.startswith("data:") or url.startswith("#"):
            continue
        if EXTERNAL.match(url):
            problems.append(f"{where}: style sheet loads {url!r} from outside the site")
        elif path is not None:
            target = (path.parent / unquote(urlsplit(url).path)).resolve()
            if not target.is_file():
                problems.append(f"{where}: style sheet's {url!r} is missing")
    return problems


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    problems = check(Path(argv[1]))
    for p in problems:
        print(p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
