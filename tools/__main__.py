import sys

from torobo.tools.cli import main

sys.exit(main())
