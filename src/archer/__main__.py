"""``python -m archer`` works like the ``archer`` command."""

from archer.cli import main

main()
