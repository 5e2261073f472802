"""Sphinx configuration of the fastbridge documentation site (MyST markdown pages).

Build (warnings are errors, as in CI's tests/test_docs.py):

    python -m sphinx -W --keep-going -b html docs docs/_build/html
"""

import importlib.metadata
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "fastbridge"
author = "the fastbridge developers"
release = importlib.metadata.version("fastbridge")

extensions = ["myst_parser", "fastbridge_docs"]
exclude_patterns = ["_build"]

html_theme = "alabaster"
html_title = f"fastbridge {release}"
