"""The `tendax` command line (`tendax <model> <action> [options]`).

The layer above the models and `tendax.plot`: argument parsing, printing and files.
`main` is the console script; `build_parser` the argument parser. Importing this
package, or building the parser, loads neither jax nor the models.
"""

from ._main import build_parser as build_parser
from ._main import main as main
