"""``python -m omm_coreshell``: the ``omm-coreshell`` command line, for where the console script is not
on the PATH (``python -m omm_coreshell run demo --out runs/demo``)."""

from .cli.main import entry_point

if __name__ == "__main__":
    entry_point()
