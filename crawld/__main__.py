"""`python -m crawld …` is the `crawld` command."""

import sys

from crawld.tools.cli import main

sys.exit(main())
