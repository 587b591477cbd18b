"""The `tendax` command line (`tendax <model> <action> [options]`)."""

from ._main import build_parser as build_parser
from ._main import main as main
