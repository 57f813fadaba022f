"""The built-site checker (docs/tools/check_site.py) on small sites made here."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("check_site", ROOT / "docs" / "tools" / "check_site.py")
check_site = importlib.util.module_from_spec(spec)
spec.loader.exec_module(check_site)


def site(tmp_path, pages, files=()):
    for name, text in pages.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    for name in files:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(b"x")
    return tmp_path


def test_a_sound_site_passes(tmp_path):
    root = site(tmp_path, {
        "index.html": '<a href="api/page.html#f">x</a><img src="_images/a.png"><script src="_static/s.js"></script>'
                      '<a href="https://example.org/">outside, a plain link</a><link rel="next" href="api/page.html">',
        "api/page.html": '<h1 id="f">F</h1><a href="../index.html">up</a><a href="#f">self</a>',
        "_static/style.css": "body { background: url('bg.png') }",
    }, files=["_images/a.png", "_static/s.js", "_static/bg.png"])
    assert check_site.check(root) == []


def test_broken_links_images_and_anchors_are_found(tmp_path):
    root = site(tmp_path, {
        "index.html": '<a href="missing.html">x</a><img src="_images/gone.png"><a href="other.html#nope">y</a>',
        "other.html": '<p id="here">z</p>',
        "_static/style.css": "@font-face { src: url(fonts/absent.woff2) }",
    })
    problems = "\n".join(check_site.check(root))
    assert "missing.html" in problems
    assert "_images/gone.png" in problems
    assert "no id 'nope'" in problems
    assert "fonts/absent.woff2" in problems


def test_assets_from_outside_the_site_are_errors(tmp_path):
    root = site(tmp_path, {
        "index.html": '<script src="https://cdn.example.org/mathjax.js"></script>'
                      '<link rel="stylesheet" href="//fonts.example.org/css">'
                      '<img src="http://example.org/a.png">',
        "_static/theme.css": "@import 'https://fonts.example.org/font.css';",
    })
    problems = check_site.check(root)
    assert len(problems) == 4
    assert all("outside the site" in p for p in problems)
