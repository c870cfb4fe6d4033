"""`python -m ctroad` is the `ctroad` command."""
import sys

from ctroad.cli import main

sys.exit(main())
