import sys

from flexjoint.cli import main

sys.exit(main())
