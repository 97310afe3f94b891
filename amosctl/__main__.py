"""`python -m amosctl` is the same as the `amosctl` console script."""

from amosctl.cli import main

main()
