import sys

from opencsi.commands.cli import main

sys.exit(main())
