import sys

from olident.cli import main

sys.exit(main())
