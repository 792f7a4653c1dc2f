import sys

from opencsi.cli import main

sys.exit(main())
