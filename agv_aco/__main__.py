import sys

from agv_aco.cli import main

sys.exit(main())
