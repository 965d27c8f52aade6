import sys

from tissuesim.cli import main

sys.exit(main())
