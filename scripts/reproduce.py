"""The study's experiments at a size: ``python scripts/reproduce.py EXPERIMENT --size scaled``.

The same as ``omm-coreshell reproduce``; the experiments live in omm_coreshell.study
(tables, scaling, experiments, figures).
"""

import sys

from omm_coreshell.cli.main import main, parse_args

if __name__ == "__main__":
    sys.exit(main(parse_args(["reproduce", *sys.argv[1:]])))
