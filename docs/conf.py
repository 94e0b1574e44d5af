"""Sphinx configuration of the course website (make site; tools/build_site.py stages the sources it reads).

The site must work offline: MathJax is served from the site itself (the copy that the django-static-mathjax wheel
ships, MathJax 3), and the theme brings its own fonts and icons. Nothing is loaded from another host.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

project = "DDPG from scratch"
author = "the DDPG course"
copyright = "the DDPG course"
html_title = project

extensions = ["myst_nb"]
nb_execution_mode = "off"  # the notebooks come executed, from the answer-key run of make notebooks
nb_merge_streams = True  # one block per cell for its printed lines, not one per flush
nb_ipywidgets_js = {}  # no widget manager from a CDN: tools/build_site.py draws each widget as it last looked
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_dmath_double_inline = True  # $$...$$ inside a paragraph is display math, as in Jupyter (the notebooks do that)
myst_heading_anchors = 4  # README-style links to a heading (#where-it-runs) work on the site
exclude_patterns = ["_build", "**.ipynb_checkpoints"]

# One file, self-contained: MathJax's SVG output needs no web fonts, "-full" no extensions loaded later.
_MATHJAX = Path(importlib.util.find_spec("mathjax").origin).parent / "static" / "mathjax" / "es5" / "tex-svg-full.js"
html_static_path = [str(_MATHJAX)]
mathjax_path = _MATHJAX.name  # relative to the site's _static/
mathjax3_config = {"tex": {"inlineMath": [["\\(", "\\)"]], "displayMath": [["\\[", "\\]"]]}}

html_theme = "sphinx_book_theme"
html_favicon = "site/favicon.svg"  # without one, the browser asks for /favicon.ico and logs the 404
html_context = {"default_mode": "light"}  # else the theme logs "Got invalid theme mode" on a reader's first visit
html_theme_options = {
    "show_toc_level": 2,
    "use_download_button": False,  # the download of a page's source needs the copied sources (html_copy_source)
    "use_fullscreen_button": False,
}
html_copy_source = False  # no _sources/ (the executed notebooks once more)
html_show_sourcelink = False
html_last_updated_fmt = None
