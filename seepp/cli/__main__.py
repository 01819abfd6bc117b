"""`python -m seepp.cli`: the same as the `seepp` command."""

from seepp.cli import main

main()
